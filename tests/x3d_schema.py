"""The X3D 3.3 schema from ``../shared/x3d-schema``, and validation that survives libxml2's
internal error on pattern checks of very long attribute values."""

from __future__ import annotations

import re
from functools import cache

from lxml import etree

from corpus import SHARED

SCHEMA_PATH = SHARED / "x3d-schema" / "x3d-3.3.xsd"
LONG = 20_000  # attribute values longer than this are cut for the second try
_NUMERIC = re.compile(r"[-+0-9.eE, \n\t]+\Z")


@cache  # compiled once per test run (1-2 s), whichever test module asks first
def load_schema() -> etree.XMLSchema | None:
    if not SCHEMA_PATH.exists():
        return None
    return etree.XMLSchema(etree.parse(str(SCHEMA_PATH)))


def required_schema() -> etree.XMLSchema:
    """:func:`load_schema` for a test that needs it: skipped when the folder is absent."""
    import pytest

    loaded = load_schema()
    if loaded is None:
        pytest.skip("../shared/x3d-schema is absent")
    return loaded


def shorten(value: str, limit: int = LONG) -> str:
    """A valid prefix of a long numeric list: cut at a tuple boundary (", ") when it has them,
    else at a number boundary, keeping the count of numbers a multiple of a tuple's width."""
    if len(value) <= limit or not _NUMERIC.match(value):
        return value
    if ", " in value:
        cut = value.rfind(", ", 0, limit)
        return value[:cut] if cut > 0 else value
    cut = value.rfind(" ", 0, limit)
    numbers = value[:cut].split()
    keep = len(numbers) - len(numbers) % 12  # 12: a multiple of every tuple width (1..4)
    return " ".join(numbers[: max(keep, 1)])


def shortened_copy(root: etree._Element) -> etree._Element:
    copy = etree.fromstring(etree.tostring(root), etree.XMLParser(huge_tree=True))
    for element in copy.iter():
        for name, value in element.attrib.items():
            if len(value) > LONG:
                element.set(name, shorten(value))
    return copy


def validation_errors(schema: etree.XMLSchema, root: etree._Element) -> list[str]:
    """Schema errors of the document; on libxml2's internal error (seen with very long pattern
    checked values) the document is checked again with long numeric values shortened."""
    if schema.validate(root):
        return []
    errors = [f"{e.line}: {e.message}" for e in schema.error_log]
    if any("internal error" in e.lower() for e in errors):
        if schema.validate(shortened_copy(root)):
            return []
        errors = [f"{e.line}: {e.message}" for e in schema.error_log]
    return errors


def dangling_references(root: etree._Element) -> list[str]:
    """USE, fromNode and toNode values naming no DEF (libxml2 does not check IDREFs)."""
    defined = {e.get("DEF") for e in root.iter() if e.get("DEF") is not None}
    return [
        f"{element.sourceline}: {attr}={element.get(attr)}"
        for element in root.iter()
        for attr in ("USE", "fromNode", "toNode")
        if element.get(attr) is not None and element.get(attr) not in defined
    ]
