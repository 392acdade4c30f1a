"""The two round trips over every VRML97 file of the shared corpus (outside broken/).

Semantic: parse(write(parse(x))) == parse(x), compared as plain data (bit-exact numbers,
DEF/USE sharing, PROTOs, ROUTEs, header and leading comments).
Fixed point: write(parse(write(parse(x)))) == write(parse(x)), text for text.
"""

from __future__ import annotations

import pytest

import vrmltools
from corpus import ids, vrml97_files
from vrmltools.model.plain import to_plain

FILES = vrml97_files()
pytestmark = pytest.mark.skipif(not FILES, reason="../shared/corpus is absent")


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_semantic_and_fixed_point_round_trip(entry):
    scene = vrmltools.load(entry.path)
    text = vrmltools.dump(scene)
    again = vrmltools.parse(text, str(entry.path))
    assert to_plain(again) == to_plain(scene)
    assert vrmltools.dump(again) == text
    assert not [d for d in again.diagnostics if d.is_error]


def test_corpus_is_large_enough_to_mean_something():
    assert len(FILES) > 200


@pytest.mark.parametrize("breaks", ["\n", "\r", "\r\n"])
def test_a_comment_with_line_breaks_stays_a_comment(breaks):
    # an X3D meta's content, or a library user's comment, may hold line breaks: the text
    # after one must come back as comment, not as statements
    scene = vrmltools.parse("#VRML V2.0 utf8\nGroup { }\n")
    scene.comments.append(f" one{breaks}DEF Injected Transform {{ }}{breaks}two")
    again = vrmltools.parse(vrmltools.dump(scene))
    assert "Injected" not in again.defs and len(again.statements) == 1
    assert again.comments[-3:] == [" one", "DEF Injected Transform { }", "two"]
