"""VRML97 names <-> X3D IDs: escaped to NCNames, made unique, and read back unchanged."""

from __future__ import annotations

import re

from hypothesis import given
from hypothesis import strategies as st

from vrmltools.x3d.ids import IdTable, decode_id, encode_name

NCNAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
# VRML97 names: no control characters, space, quotes, '#', ',', '.', brackets, braces, '\'.
_REST = st.characters(
    blacklist_characters="\"#',.[\\]{}", blacklist_categories=("Cc", "Cs", "Zs", "Zl", "Zp")
)
NAMES = st.text(_REST, min_size=1, max_size=12).filter(
    lambda n: not n[0].isdigit() and n[0] not in "+-"
)


@given(NAMES)
def test_every_name_becomes_an_ncname_and_reads_back(name):
    encoded = encode_name(name)
    assert NCNAME.match(encoded)
    assert decode_id(encoded) == name


@given(st.lists(NAMES, min_size=1, max_size=6))
def test_ids_are_unique_and_read_back(names):
    table, defined = IdTable(), set()
    for key, name in enumerate(names):
        found = table.id_of(key, name)
        assert decode_id(found, defined) == name
        defined.add(found)
    assert len(set(table.by_node.values())) == len(names)


def test_plain_names_stay_and_foreign_dots_are_kept_apart():
    assert encode_name("Ball_2") == "Ball_2"
    assert decode_id("Box.001") == "Box_001"  # Blender's names: not our suffix
    assert decode_id("A.2", {"A"}) == "A"
