"""The Python twin of web/src/core/inert.ts on the shared vectors (tests/vectors/inert.json)."""

from __future__ import annotations

import json
from pathlib import Path

from isohypse.shading.inert import inert, js_trim

VECTORS = json.loads((Path(__file__).parent / "vectors" / "inert.json").read_text("utf-8"))


def test_cases_alone_and_as_trimmed_labels() -> None:
    for case in VECTORS["cases"]:
        assert inert(case["text"]) == case["inert"], case
        assert inert(js_trim(case["text"])) == case["label"], case


def test_exactly_the_shared_ranges_over_the_bmp() -> None:
    ranges = VECTORS["hazards"]
    wrong = []
    for cp in range(0x10000):
        if 0xD800 <= cp <= 0xDFFF:
            continue
        hazard = any(a <= cp <= b for a, b in ranges)
        expected = f"[U+{cp:04X}]" if hazard else chr(cp)
        if inert(chr(cp)) != expected:
            wrong.append(cp)
    assert wrong == []


def test_astral_text_kept() -> None:
    assert inert("\U0001f469\u200d\U0001f52c \U000e0001") == "\U0001f469\u200d\U0001f52c \U000e0001"
