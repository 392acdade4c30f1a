"""The VRML97 field types (ISO/IEC 14772-1 clause 5) as a table.

Each type has a value *kind* (how its text reads), a *width* (numbers per value) and
whether it is multi-valued.  Readers and writers dispatch on this table.
"""

from __future__ import annotations

from typing import NamedTuple


class FieldType(NamedTuple):
    name: str
    kind: str  # bool | int | float | string | image | node
    width: int  # numbers per single value (0 for non-numeric kinds)
    multi: bool


_ROWS = [
    ("SFBool", "bool", 0, False),
    ("SFInt32", "int", 1, False),
    ("SFFloat", "float", 1, False),
    ("SFTime", "float", 1, False),
    ("SFVec2f", "float", 2, False),
    ("SFVec3f", "float", 3, False),
    ("SFColor", "float", 3, False),
    ("SFRotation", "float", 4, False),
    ("SFString", "string", 0, False),
    ("SFImage", "image", 0, False),
    ("SFNode", "node", 0, False),
    ("MFInt32", "int", 1, True),
    ("MFFloat", "float", 1, True),
    ("MFTime", "float", 1, True),
    ("MFVec2f", "float", 2, True),
    ("MFVec3f", "float", 3, True),
    ("MFColor", "float", 3, True),
    ("MFRotation", "float", 4, True),
    ("MFString", "string", 0, True),
    ("MFNode", "node", 0, True),
]

FIELD_TYPES: dict[str, FieldType] = {row[0]: FieldType(*row) for row in _ROWS}

ACCESS_KINDS = ("eventIn", "eventOut", "field", "exposedField")
