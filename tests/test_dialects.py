"""Files of other dialects get a clear refusal with their own code."""

from __future__ import annotations

import pytest

import vrmltools
from corpus import entries, ids
from vrmltools.errors import UnsupportedFormatError

# X3D XML is read since the X3D reader (tests/test_x3d_reader.py); the classic encoding is not.
OTHER = [e for e in entries() if e.dialect in ("vrml1", "x3d-classic")]
CODE = {"vrml1": "V110", "x3d-classic": "V112"}


@pytest.mark.skipif(not OTHER, reason="../shared/corpus is absent")
@pytest.mark.parametrize("entry", OTHER, ids=ids(OTHER))
def test_other_dialects_are_refused_clearly(entry):
    with pytest.raises(UnsupportedFormatError) as caught:
        vrmltools.load(entry.path)
    diagnostic = caught.value.first
    assert diagnostic.code == CODE[entry.dialect]
    assert (diagnostic.location.line, diagnostic.location.column) == (1, 1)


def test_vrml1_message_says_so():
    with pytest.raises(UnsupportedFormatError, match=r"VRML 1\.0 is not supported"):
        vrmltools.parse("#VRML V1.0 ascii\nSeparator { Cube { } }\n")


def test_missing_header_is_a_warning_and_reading_goes_on():
    scene = vrmltools.parse("Transform { translation 1 2 3 }\n")
    assert [d.code for d in scene.diagnostics] == ["V105"]
    assert scene.nodes[0]["translation"] == (1.0, 2.0, 3.0)


def test_header_with_extra_spaces_is_read_with_a_warning():
    scene = vrmltools.parse("#VRML    V2.0 utf8\nGroup { }\n")
    assert [d.code for d in scene.diagnostics] == ["V106"]
    assert vrmltools.dump(scene).startswith("#VRML V2.0 utf8\n")


@pytest.mark.parametrize(
    ("header", "codes"), [("#VRML V2.0 utf8x", ["V106"]), ("#VRML V2.0 utf8\tx", [])]
)
def test_an_encoding_name_that_only_starts_with_utf8_is_warned(header, codes):
    assert [d.code for d in vrmltools.parse(f"{header}\nGroup {{ }}\n").diagnostics] == codes


def test_header_tail_is_kept():
    scene = vrmltools.parse("#VRML V2.0 utf8 CosmoWorlds V1.0\nGroup { }\n")
    assert vrmltools.dump(scene).splitlines()[0] == "#VRML V2.0 utf8 CosmoWorlds V1.0"
