"""VRML97 names <-> X3D IDs: escaped to NCNames, made unique, and read back unchanged; any
string as an NMTOKEN (an X3D H-Anim name)."""

from __future__ import annotations

import re

from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree
from x3d_schema import load_schema

from vrmltools.x3d.ids import IdTable, as_nmtoken, decode_id, encode_name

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


@settings(deadline=None)  # the first example compiles the schema
@given(st.text(st.characters(blacklist_categories=("Cs",)), max_size=12))
def test_any_string_becomes_an_nmtoken_the_x3d_schema_takes(text):
    """as_nmtoken: "" or an X3D HAnimJoint name the schema validates; a token stays as it is,
    and making one twice changes nothing more."""
    schema = load_schema()
    token = as_nmtoken(text)
    assert as_nmtoken(token) == token
    assert len(token) == len(text.strip())
    if token and schema is not None:
        joint = etree.fromstring(
            b'<X3D profile="Full" version="3.3"><Scene><HAnimJoint/></Scene></X3D>'
        )
        joint[0][0].set("name", token)
        assert schema.validate(joint), token


def test_nmtokens_keep_what_a_name_may_hold():
    assert as_nmtoken("l_hip") == "l_hip"
    assert as_nmtoken("1.1:a-b") == "1.1:a-b"  # digits, dots, colons and hyphens anywhere
    assert as_nmtoken("Kopfé") == "Kopfé"
    assert as_nmtoken("Humanoid Root") == "Humanoid_Root"
    assert as_nmtoken(" HumanoidRoot\t") == "HumanoidRoot"
    assert as_nmtoken("a|b(c)") == "a_b_c_"
    assert as_nmtoken("") == as_nmtoken("  ") == ""
