"""Typing, scoping and checking after the parse: DEF/USE, PROTO, IS, ROUTE, node classes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vrmltools
from vrmltools.codes import CODES
from vrmltools.errors import VrmlError

H = "#VRML V2.0 utf8\n"


def codes_of(text: str) -> list[str]:
    try:
        scene = vrmltools.parse(H + text)
    except VrmlError as error:
        return [d.code for d in error.diagnostics]
    return [d.code for d in scene.diagnostics]


def test_use_is_the_same_node():
    scene = vrmltools.parse(H + "DEF A Group { } Transform { children [ USE A USE A ] }")
    kids = scene.nodes[1]["children"]
    assert kids[0] is kids[1] is scene.defs["A"]


def test_mf_numbers_are_arrays_of_shape_n_by_width():
    node = vrmltools.parse(H + "Coordinate { point [ 1 2 3, 4 5 6 ] }").nodes[0]
    assert node["point"].shape == (2, 3) and node["point"].dtype == np.float64
    idx = vrmltools.parse(H + "IndexedFaceSet { coordIndex [ 0 1 2 -1 ] }").nodes[0]
    assert idx["coordIndex"].dtype == np.int32 and idx["coordIndex"].tolist() == [0, 1, 2, -1]


def test_defaults_come_from_the_node_table():
    node = vrmltools.parse(H + "Transform { }").nodes[0]
    assert node["scale"] == (1.0, 1.0, 1.0) and node["bboxSize"] == (-1.0, -1.0, -1.0)
    assert vrmltools.parse(H + "NavigationInfo { }").nodes[0]["type"] == ["WALK", "ANY"]
    assert vrmltools.parse(H + "ElevationGrid { }").nodes[0]["xSpacing"] == 1.0


def test_proto_body_is_its_own_namespace():
    text = "DEF A Group { } PROTO P [ ] { Group { children USE A } } P { }"
    assert "V400" in codes_of(text)


def test_proto_interface_gives_typed_instance_fields():
    scene = vrmltools.parse(
        H
        + "PROTO P [ exposedField SFVec3f t 1 2 3 field MFFloat k [ ] ] { Transform { translation IS t } }"
        " P { t 4 5 6 } P { }"
    )
    first, second = scene.nodes
    assert first["t"] == (4.0, 5.0, 6.0) and second["t"] == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    ("text", "code"),
    [
        ("Group { children USE X }", "V400"),
        ("DEF A Group { children USE A }", "V401"),
        ("ROUTE A.x TO B.y", "V402"),
        ("Transform { translation IS t }", "V500"),
        ("PROTO P [ ] { Transform { translation IS t } }", "V501"),
        ("PROTO P [ field SFFloat t 0 ] { Transform { translation IS t } }", "V502"),
        ("PROTO P [ exposedField SFVec3f t 0 0 0 ] { Transform { bboxCenter IS t } }", "V503"),
        ("PROTO P [ ] { }", "V504"),
        ("PROTO P [ field SFInt32 a 1 field SFInt32 a 2 ] { Group { } }", "V505"),
        ("PROTO P [ eventIn SFBool set_a exposedField SFBool a TRUE ] { Group { } }", "V505"),
        ("Box { size 1 1 }", "V303"),
        ("Box { size 1 1 1 size 2 2 2 }", "V306"),
        ("Transform { set_translation 1 2 3 }", "V304"),
        ("Group { field SFInt32 a 1 }", "V307"),
        ("Shape { geometry Material { } }", "V305"),
        ("Material { }", "V305"),
        ("Collision { collide true }", "V310"),
        ("Box { size big }", "V316"),
        ("Group { children [ NULL ] }", "V315"),
        ("DEF A Group { } DEF A Group { }", "V406"),
        (
            "DEF T TimeSensor { } DEF P PositionInterpolator { } ROUTE T.isActive TO P.set_fraction",
            "V405",
        ),
        (
            "DEF T TimeSensor { } DEF P PositionInterpolator { } ROUTE T.set_fraction TO P.set_fraction",
            "V403",
        ),
        (
            "DEF T TimeSensor { } DEF P PositionInterpolator { } ROUTE T.fraction_changed TO P.value_changed",
            "V404",
        ),
        (
            "ROUTE T.fraction_changed TO P.set_fraction DEF T TimeSensor { } DEF P PositionInterpolator { }",
            "V409",
        ),
        ("ScalarInterpolator { key [ 1 0 ] keyValue [ 0 1 ] }", "V602"),
        ("PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0 ] }", "V605"),
        (
            "Shape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0 ] } coordIndex [ 0 1 -1 ] } }",
            "V604",
        ),
        (
            "Shape { geometry ElevationGrid { xDimension 3 zDimension 3 height [ 0 0 0 0 ] } }",
            "V604",
        ),
        ("PROTO Q [ field SFFloat TO 1 ] { Group { } }", "V314"),
        ('Script { eventIn SFBool TRUE url "javascript:" }', "V314"),
        ("Script { field SFInt32 a 1 field SFInt32 a 2 }", "V505"),
        ("PROTO Box [ ] { Group { } }", "V511"),
        ("Foo { bar 1 }", "V301"),
        ("Box { sizes 1 1 1 }", "V302"),
        ("Switch { whichChoice 4294967296 }", "V303"),
        ("PixelTexture { image 2 2 1 0 }", "V303"),
    ],
)
def test_each_rule_has_its_code(text, code):
    assert code in codes_of(text), codes_of(text)


@pytest.mark.parametrize(
    "body",
    [
        "Shape { geometry IndexedFaceSet { coord Coordinate { point IS p } coordIndex [ 0 1 2 -1 ] } }",
        "Shape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }"
        " coordIndex [ 0 1 2 -1 ] color Color { color IS c } } }",
        "PositionInterpolator { key [ 0 1 ] keyValue IS v }",
        "Shape { geometry ElevationGrid { xDimension 2 zDimension 2 height IS h } }",
    ],
)
def test_counts_are_not_checked_against_a_field_an_is_sets(body):
    """In a PROTO body an IS-connected field holds the instance's value, not the one
    written there (4.8.3): the counts it would be checked against are unknown."""
    interface = (
        "exposedField MFVec3f p [ ] exposedField MFColor c [ ] exposedField MFVec3f v [ ]"
        " field MFFloat h [ ]"
    )
    codes = codes_of(f"PROTO P [ {interface} ] {{ {body} }} P {{ }}")
    assert "V604" not in codes and "V605" not in codes, codes


@pytest.mark.parametrize(
    "body",
    [
        "PROTO P [ eventIn SFVec3f e ] { Group { bboxCenter IS e } }\nP { }\n",
        "PROTO P [ exposedField SFVec3f t 0 0 0 ] { Transform { bboxCenter IS t } }\nP { }\n",
    ],
)
def test_an_is_of_the_wrong_access_is_warned_of_and_kept_as_written(body):
    """V503 is a warning, so the IS stays (a sweep found fmt and x3d dropping it, on a
    corpus file too: castle-demo-models' proto_other.wrl)."""
    scene = vrmltools.parse("#VRML V2.0 utf8\n" + body)
    assert [d.code for d in scene.diagnostics] == ["V503"]
    assert "kept as written" in scene.diagnostics[0].message
    assert "bboxCenter IS " in vrmltools.dump(scene)
    again = vrmltools.parse(vrmltools.dump(scene))
    assert vrmltools.dump(again) == vrmltools.dump(scene)


def test_errors_and_warnings_follow_the_code_table():
    with pytest.raises(VrmlError):
        vrmltools.parse(H + "Box { size 1 1 }")
    scene = vrmltools.parse(H + "Foo { bar 1 }")
    assert all(CODES[d.code].severity == "warning" for d in scene.diagnostics)


def test_route_aliases_of_exposed_fields():
    scene = vrmltools.parse(
        H + "DEF A Transform { } DEF B Transform { }"
        " ROUTE A.translation_changed TO B.set_translation ROUTE A.translation TO B.translation"
    )
    assert not scene.diagnostics
    assert scene.routes[0].source_node is scene.defs["A"]


def test_script_may_hold_itself_and_its_interface_types_fields():
    scene = vrmltools.parse(
        H + "DEF S Script { field SFNode me USE S field SFFloat f 1.5 eventIn SFBool go }"
    )
    script = scene.defs["S"]
    assert script.interface[0].value is script and script.interface[1].value == 1.5


@pytest.mark.parametrize(
    "text",
    [
        "Box { sizes 1 . 2 }",
        "Foo { bar [ 1, 2. . ] }",
        "IndexedFaceSet { coordIndex [ 0, 1, 2 # a comment\n 3 . 4 ] }",
        "Coordinate { point [ 0 0 0, # a comment\n 1 . 1 ] }",
    ],
)
def test_a_bad_number_is_a_located_error_wherever_it_is(text):
    """Found by the fuzzers: a deleted '#' turned a comment into an unknown field holding a
    lone '.' (a bare ValueTypeError), and a '#' written into a list split it into runs, one
    of them bad (an AttributeError)."""
    with pytest.raises(VrmlError) as caught:
        vrmltools.parse(H + text, "bad.wrl")
    (diagnostic,) = [d for d in caught.value.diagnostics if d.code == "V303"]
    assert "bad number '.'" in diagnostic.message and diagnostic.location is not None
    assert str(caught.value).startswith("bad.wrl:")


def test_a_field_of_an_unknown_declared_type_is_kept_as_written():
    """Found by the byte-flip fuzzer: a PROTO field typed SFFlo$t, given a value in an
    instance, raised a KeyError; the declaration is warned of and the value kept."""
    scene = vrmltools.parse(
        H + "PROTO P [ exposedField SFFlo$t f 1 ] { Transform { } }\nP { f [ 2 3 ] }\n"
    )
    assert [d.code for d in scene.diagnostics] == ["V309"]
    assert "f [ 2 3 ]" in vrmltools.dump(scene)


def test_unknown_nodes_and_fields_are_kept_as_written():
    text = H + "CoThing { keyTypes [ HERMITE, LINEAR ] n 3 child Group { } }\nBox { sizes 1 2 3 }\n"
    scene = vrmltools.parse(text)
    again = vrmltools.dump(scene)
    assert "keyTypes [ HERMITE LINEAR ]" in again and "sizes 1 2 3" in again
    assert vrmltools.dump(vrmltools.parse(again)) == again


def test_proto_default_namespaces():
    ok = "PROTO P [ field MFNode v [ Group { children [ DEF G Group { } ] } Group { children [ USE G ] } ] ] { Group { } }"
    assert codes_of(ok) == []
    across = "PROTO P [ field SFNode a DEF G Group { } field SFNode b USE G ] { Group { } }"
    assert codes_of(across) == ["V410"]


def test_multiple_is_on_one_field_are_kept():
    scene = vrmltools.parse(
        H
        + "PROTO P [ eventIn SFBool a eventOut SFBool b ] { TimeSensor { enabled IS a enabled IS b } }"
    )
    body = scene.statements[0].body[0]
    assert body.is_maps == [("enabled", "a"), ("enabled", "b")]


def test_hex_beside_a_fraction_in_a_value_kept_as_written_is_kept_as_numbers():
    scene = vrmltools.parse("#VRML V2.0 utf8\nFoo { bar 0x10 1.5 }\n")
    assert np.asarray(scene.nodes[0].fields["bar"].items[0]).tolist() == [16.0, 1.5]


def test_an_integer_past_64_bits_is_an_error_not_a_flipped_sign():
    text = "#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coordIndex [ 9223372036854775808 ] } }\n"
    with pytest.raises(VrmlError) as caught:
        vrmltools.parse(text)
    assert caught.value.first.code == "V303" and "too large for 64 bits" in str(caught.value)
    kept = vrmltools.parse("#VRML V2.0 utf8\nFoo { bar 99999999999999999999 }\n")
    assert np.asarray(kept.nodes[0].fields["bar"].items[0]).tolist() == [1e20]


def test_a_cycle_through_a_proto_instance_s_children_is_found():
    text = (
        "#VRML V2.0 utf8\nPROTO P [ exposedField MFNode kids [ ] ] { Group { children IS kids } }\n"
        "DEF A P { kids [ USE A ] }\n"
    )
    with pytest.raises(VrmlError) as caught:
        vrmltools.parse(text)
    assert caught.value.first.code == "V401" and caught.value.location.line == 3


def test_a_proto_instance_may_still_name_itself_in_a_field_that_is_no_child():
    text = (
        "#VRML V2.0 utf8\nPROTO S [ field SFNode me NULL ] { Script { field SFNode me IS me } }\n"
        "DEF A S { me USE A }\n"
    )
    scene = vrmltools.parse(text)
    assert scene.nodes[0].fields["me"] is scene.nodes[0]


def test_a_word_among_numbers_is_located_at_the_word_not_the_bracket():
    text = "#VRML V2.0 utf8\nShape { geometry PointSet { coord Coordinate { point [ 1 2 3,\n 4 foo 5 6 ] } } }\n"
    with pytest.raises(VrmlError) as caught:
        vrmltools.parse(text, filename="w.wrl")
    assert str(caught.value.location) == "w.wrl:3:4"


def test_findings_point_at_what_is_wrong():
    """A META is located at its keyword, a ROUTE to no eventIn at its destination, and an
    unknown node type at the type, after a DEF too."""
    scene = vrmltools.parse(
        H + '\nMETA "title" "x"\nDEF T TimeSensor { } DEF P PositionInterpolator { }\n'
        "ROUTE T.fraction_changed TO P.value_changed\nDEF A Foo { }\n"
    )
    found = {d.code: (d.location.line, d.location.column) for d in scene.diagnostics}
    assert found["V114"] == (3, 1)
    assert found["V404"] == (5, 29)
    assert found["V301"] == (6, 7)


@pytest.mark.parametrize(
    ("body", "outside"),
    [
        ("Shape { appearance Appearance { material Material { shininess 2 } } }", True),
        ("Shape { geometry Sphere { radius 0 } }", True),  # (0, inf): 0 is out
        ("Shape { geometry Box { size 1 -1 1 } }", True),
        ("Shape { appearance Appearance { material Material { diffuseColor 1 1.5 0 } } }", True),
        ("SpotLight { cutOffAngle 1.5708 }", False),  # pi/2 as files write it
        ("Switch { whichChoice -2 }", False),  # VRML97: any negative chooses nothing
        ("Shape { geometry Sphere { radius 0.5 } }", False),
        (
            "PROTO P [ field SFFloat r 1 ] { Sphere { radius IS r } } Shape { geometry P { } }",
            False,
        ),
    ],
)
def test_values_outside_their_fields_range_are_warned(body, outside):
    assert ("V606" in codes_of(body)) == outside


def test_the_ranges_taken_from_x3d_are_the_x3d_schemas():
    """The rows of vrml97_ranges.tsv that come from X3D 3.3's schema still say what it says."""
    from vrmltools.spec.ranges import field_ranges
    from vrmltools.x3d.tables import FIELD_RENAMES, x3d_fields

    table, checked = x3d_fields(), 0
    for (node, field), bounds in field_ranges().items():
        theirs = table[node].get(FIELD_RENAMES.get((node, field), field))
        if bounds.low_open:  # 14772-1's positive sizes, which the schema does not bound
            continue
        assert theirs is not None, (node, field)
        assert (theirs.low, theirs.high) == (
            None if bounds.low == -math.inf else bounds.low,
            None if bounds.high == math.inf else bounds.high,
        ), (node, field)
        checked += 1
    assert checked >= 25


def test_each_null_dropped_from_a_node_list_is_pointed_at():
    scene = vrmltools.parse(H + "Group { children [ Shape { }\n  NULL Group { } NULL ] }")
    assert [len(n["children"]) for n in scene.nodes] == [2]
    places = [(d.code, d.location.line, d.location.column) for d in scene.diagnostics]
    assert places == [("V315", 3, 3), ("V315", 3, 18)]


def test_null_stays_a_value_where_a_node_may_be_null():
    scene = vrmltools.parse(
        H + "Shape { appearance NULL } PROTO P [ field SFNode n NULL ] { Group { } } P { }"
    )
    assert scene.nodes[0]["appearance"] is None
    assert scene.diagnostics == []


def test_a_route_is_given_twice_only_between_the_same_nodes():
    route = "ROUTE P.value_changed TO A.set_translation\n"
    nodes = "DEF P PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 1 1 ] }\n"
    assert "V408" in codes_of(nodes + "DEF A Transform { }\n" + route + route)
    # DEF A again names another node: the second ROUTE drives that one
    redefined = nodes + "DEF A Transform { }\n" + route + "DEF A Transform { }\n" + route
    assert codes_of(redefined) == ["V406"]
