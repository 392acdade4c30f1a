"""What a VRML97 name (a DEF name, a field, a PROTO) may hold: the grammar's ``ID``
(``grammars/vrml97.lark``; ISO/IEC 14772-1, 5.2), for the places that make or check names
outside the parser: X3D IDs read back, channel records of a stream."""

from __future__ import annotations

import re

# no control character or space, quote, '#', apostrophe, comma, period, bracket, backslash
# or brace (and no lone surrogate: a decoded escape may make one, no UTF-8 text can)
_NOT_IN_NAME = r"\x00-\x20\"#',.\[\\\]{}\x7f\ud800-\udfff"
NAME = re.compile(rf"[^{_NOT_IN_NAME}0-9+\-][^{_NOT_IN_NAME}]*")  # fullmatch a whole name
FIRST_CHAR = re.compile(rf"[^{_NOT_IN_NAME}0-9+\-]")  # no digit or sign first
NAME_CHAR = re.compile(rf"[^{_NOT_IN_NAME}]")


def as_name(text: str) -> str:
    """``text`` as a VRML97 name: each character a name cannot hold becomes ``_``, and a
    ``_`` goes before a first character that cannot start one (a digit, a sign)."""
    out = "".join(c if NAME_CHAR.fullmatch(c) else "_" for c in text)
    return out if FIRST_CHAR.match(out) else "_" + out
