"""Rewrite the key table of docs/view-state.md from shaders/params.json.

Run after changing the schema (``.venv/bin/python scripts/params_docs.py``);
``tests/test_shading_schema.py`` fails while the table is stale.
"""

from __future__ import annotations

from pathlib import Path

from isohypse.shading.schema import docs_table

BEGIN = "<!-- params.json: begin (scripts/params_docs.py writes this table) -->\n"
END = "<!-- params.json: end -->\n"


def rewrite(text: str) -> str:
    """``text`` with the table between the markers made anew."""
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + docs_table() + END + tail


if __name__ == "__main__":
    doc = Path(__file__).resolve().parents[1] / "docs" / "view-state.md"
    doc.write_text(rewrite(doc.read_text(encoding="utf-8")), encoding="utf-8")
