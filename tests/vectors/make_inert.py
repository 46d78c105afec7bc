"""Write tests/vectors/inert.json: texts and how they are shown inert, for both languages.

The expected strings are written out here by hand (not computed by either
twin), so the vectors check ``web/src/core/inert.ts`` and
``isohypse.shading.inert`` against the rule, not against each other.
``hazards`` lists the code point ranges made inert; both test suites check
every code point of the Basic Multilingual Plane against them.
"""

from __future__ import annotations

import json
from pathlib import Path

HAZARD_RANGES = [(0x00, 0x08), (0x0B, 0x0C), (0x0E, 0x1F), (0x7F, 0x9F), (0x61C, 0x61C),
                 (0x200E, 0x200F), (0x202A, 0x202E), (0x2066, 0x2069)]  # fmt: skip

CASES = [
    # (text, inert(text), inert(text.trim()) as a label is shown)
    ("report\u202egpj.exe", "report[U+202E]gpj.exe", "report[U+202E]gpj.exe"),
    ("a\u2066b\u2069c\u202ad\u200fe\u061cf", "a[U+2066]b[U+2069]c[U+202A]d[U+200F]e[U+061C]f",
     "a[U+2066]b[U+2069]c[U+202A]d[U+200F]e[U+061C]f"),
    ("x\u0000y\u001bz\u007f\u0085", "x[U+0000]y[U+001B]z[U+007F][U+0085]",
     "x[U+0000]y[U+001B]z[U+007F][U+0085]"),
    ("\u202d\u202c\u202b\u2067\u2068\u200e", "[U+202D][U+202C][U+202B][U+2067][U+2068][U+200E]",
     "[U+202D][U+202C][U+202B][U+2067][U+2068][U+200E]"),
    ("Salish Sea", "Salish Sea", "Salish Sea"),
    ("Baie-Comeau \u00e9 \u00fc \u00df", "Baie-Comeau \u00e9 \u00fc \u00df",
     "Baie-Comeau \u00e9 \u00fc \u00df"),
    ("\u05e9\u05dc\u05d5\u05dd \u0639\u0631\u0628\u0649", "\u05e9\u05dc\u05d5\u05dd \u0639\u0631\u0628\u0649",
     "\u05e9\u05dc\u05d5\u05dd \u0639\u0631\u0628\u0649"),
    ("line 1\nline 2\tend\r", "line 1\nline 2\tend\r", "line 1\nline 2\tend"),
    ("\U0001f469\u200d\U0001f52c team", "\U0001f469\u200d\U0001f52c team",
     "\U0001f469\u200d\U0001f52c team"),
    # Trimmed as JavaScript trims: U+001F and U+0085 are shown, U+FEFF and U+3000 go.
    ("\u001f peak \u0085", "[U+001F] peak [U+0085]", "[U+001F] peak [U+0085]"),
    ("\ufeff\u3000 peak\u00a0\u2028", "\ufeff\u3000 peak\u00a0\u2028", "peak"),
    ("", "", ""),
]


def main() -> None:
    cases = ",\n  ".join(json.dumps({"text": t, "inert": i, "label": lab}) for t, i, lab in CASES)
    text = f'{{\n "hazards": {json.dumps([list(r) for r in HAZARD_RANGES])},\n "cases": [\n  {cases}\n ]\n}}\n'
    json.loads(text)
    Path(__file__).with_name("inert.json").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
