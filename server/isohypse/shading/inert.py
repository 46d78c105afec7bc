"""Text from people shown inert: bidi controls and control characters as their codes.

Twin of ``web/src/core/inert.ts`` (checked on ``tests/vectors/inert.json``).
A bidirectional override (U+202E) would reverse what follows it, and
isolates, embeddings and control characters would reorder or hide text, so
that "gpj.exe" reads "exe.jpg" or a name impersonates another. Each such
character is written as ``[U+XXXX]`` instead, visibly; tabs and newlines stay.
"""

from __future__ import annotations

import re

#: Bidi embeddings, overrides, isolates and marks; C0 and C1 controls but tab,
#: line feed and carriage return; DEL (the same class as inert.ts's HAZARDS).
HAZARDS = re.compile(
    "[\u0000-\u0008\u000b\u000c\u000e-\u001f\u007f-\u009f\u061c\u200e\u200f"
    "\u202a-\u202e\u2066-\u2069]"
)

#: What JavaScript's ``String.prototype.trim`` removes (WhiteSpace and
#: LineTerminator), which differs from ``str.strip``: strip also removes
#: U+001C-U+001F and U+0085 (hazards to be shown) and keeps U+FEFF.
_JS_SPACE = "\t\n\u000b\u000c\r \u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000\ufeff"
_JS_TRIM = re.compile(f"^[{_JS_SPACE}]+|[{_JS_SPACE}]+$")


def inert(text: str) -> str:
    """``text`` with every bidi control and control character written as ``[U+XXXX]``."""
    return HAZARDS.sub(lambda m: f"[U+{ord(m.group()):04X}]", text)


def js_trim(text: str) -> str:
    """``text.trim()`` as JavaScript does it (the viewer trims before it shows a title)."""
    return _JS_TRIM.sub("", text)
