"""The code table is data: every example gives its code, and the docs table is generated."""

from __future__ import annotations

from pathlib import Path

import pytest

import vrmltools
from vrmltools.codes import CODES, markdown_table
from vrmltools.errors import VrmlError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "diagnostics.md"
VRML_EXAMPLES = [
    c for c in CODES.values() if c.example and not c.example.startswith("(") and c.code[0] == "V"
]


def codes_found(text: str) -> list[str]:
    try:
        return [d.code for d in vrmltools.parse(text).diagnostics]
    except VrmlError as error:
        return [d.code for d in error.diagnostics]


@pytest.mark.parametrize("code", VRML_EXAMPLES, ids=[c.code for c in VRML_EXAMPLES])
def test_example_gives_its_code(code):
    text = code.example if code.example.startswith("#") else "#VRML V2.0 utf8\n" + code.example
    if code.code == "V105":
        text = code.example
    assert code.code in codes_found(text)


X3D_EXAMPLES = [
    c for c in CODES.values() if c.example and not c.example.startswith("(") and c.code[0] == "X"
]


@pytest.mark.parametrize("code", X3D_EXAMPLES, ids=[c.code for c in X3D_EXAMPLES])
def test_x3d_example_gives_its_code_when_written_as_x3d(code):
    from vrmltools.x3d.writer import to_x3d

    _, found = to_x3d(vrmltools.parse("#VRML V2.0 utf8\n" + code.example))
    assert code.code in [d.code for d in found]


def test_docs_table_is_generated_from_the_codes():
    assert DOCS.read_text(encoding="utf-8") == markdown_table()


def test_codes_are_well_formed():
    for key, code in CODES.items():
        assert key == code.code and code.severity in ("error", "warning") and code.title
