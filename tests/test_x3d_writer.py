"""VRML97 -> X3D XML: encodings, containerField, DEF/USE, PROTOs, Scripts, ROUTEs, profiles,
value ranges; and every corpus world written as X3D validates against the X3D 3.3 schema."""

from __future__ import annotations

import numpy as np
import pytest
from lxml import etree
from x3d_schema import dangling_references, required_schema, shorten, validation_errors

import vrmltools
from corpus import entries, ids, vrml97_files
from vrmltools.spec.fieldtypes import FIELD_TYPES
from vrmltools.spec.nodes import BUILTIN_NODES
from vrmltools.syntax.reader import read_value
from vrmltools.x3d.encoding import decode
from vrmltools.x3d.tables import CHANGED_DEFAULTS, x3d_fields
from vrmltools.x3d.writer import choose_profile, dump_x3d, to_x3d

FILES = vrml97_files()
X3D_FILES = [e for e in entries() if e.dialect == "x3d-xml"]


def x3d(text: str) -> tuple[etree._Element, list[str]]:
    root, diagnostics = to_x3d(vrmltools.parse("#VRML V2.0 utf8\n" + text))
    return root, [f"{d.location}: {d.code}" for d in diagnostics]


def scene_of(text: str) -> etree._Element:
    root, _ = x3d(text)
    found = root.find("Scene")
    assert found is not None
    return found


@pytest.fixture(scope="session")
def schema() -> etree.XMLSchema:
    return required_schema()


def test_document_has_declaration_doctype_version_and_profile():
    data, _ = dump_x3d(vrmltools.parse("#VRML V2.0 utf8\nShape { geometry Box { } }"))
    assert data.startswith(b'<?xml version="1.0" encoding="UTF-8"?>\n<!DOCTYPE X3D PUBLIC')
    root = etree.fromstring(data)
    assert (root.get("version"), root.get("profile")) == ("3.3", "Interchange")


def test_field_types_use_the_x3d_encoding():
    scene = scene_of(
        'Transform { translation 1 0.5 -2 children [ Shape { geometry Text { string [ "a" "b\\"c" ] } } ] }'
        "\nCollision { collide FALSE }"
        "\nShape { geometry IndexedFaceSet { coordIndex [ 0 1 2 -1 ] coord Coordinate { point [ 0 0 0, 1 0 0 ] } } }"
    )
    transform, collision, shape = scene
    assert transform.get("translation") == "1 0.5 -2"
    assert transform.find("Shape/Text").get("string") == '"a" "b\\"c"'
    assert collision.get("enabled") == "false"  # VRML97 collide is X3D enabled
    faces = shape.find("IndexedFaceSet")
    assert faces.get("coordIndex") == "0 1 2 -1"
    assert faces.find("Coordinate").get("point") == "0 0 0, 1 0 0"


def test_container_field_only_where_it_differs_from_the_default():
    scene = scene_of(
        "LOD { level [ Shape { } ] } Switch { choice [ Group { } ] }Collision { proxy Shape { } }"
    )
    assert scene[0][0].get("containerField") is None  # LOD.level is X3D LOD.children
    assert scene[1][0].get("containerField") is None
    assert scene[2][0].get("containerField") == "proxy"


def test_def_is_written_once_and_use_after():
    scene = scene_of("DEF A Group { } Group { children [ USE A USE A ] } DEF A Group { }")
    assert scene[0].get("DEF") == "A"
    assert [e.get("USE") for e in scene[1]] == ["A", "A"]
    assert scene[2].get("DEF") == "A.2"  # X3D IDs are unique; the reader strips the suffix


def test_names_that_are_not_ncnames_are_escaped():
    scene = scene_of("DEF a:b|c Group { }")
    assert scene[0].get("DEF") == "a_x003A_b_x007C_c"


def test_protos_interfaces_is_and_instances():
    scene = scene_of(
        "PROTO P [ field SFVec3f t 1 2 3 field SFNode n NULL ] { Transform { translation IS t } }"
        "\nDEF I P { t 0 0 1 n Shape { } }"
        '\nEXTERNPROTO E [ exposedField SFFloat f ] [ "e.wrl#E" "urn:x" ]'
    )
    declare, instance, extern = scene
    field = declare.find("ProtoInterface/field")
    assert field.attrib == {
        "accessType": "initializeOnly",
        "type": "SFVec3f",
        "name": "t",
        "value": "1 2 3",
    }
    connect = declare.find("ProtoBody/Transform/IS/connect")
    assert connect.attrib == {"nodeField": "translation", "protoField": "t"}
    assert (instance.tag, instance.get("name"), instance.get("DEF")) == ("ProtoInstance", "P", "I")
    values = instance.findall("fieldValue")
    assert values[0].attrib == {"name": "t", "value": "0 0 1"}
    assert values[1][0].tag == "Shape"
    assert extern.get("url") == '"e.wrl#E" "urn:x"'
    assert extern.find("field").get("accessType") == "inputOutput"


def test_script_fields_and_code_in_cdata():
    root, _ = to_x3d(
        vrmltools.parse(
            '#VRML V2.0 utf8\nDEF S Script { url "javascript: function f(v) { a = 1 < 2; }" '
            "eventIn SFFloat f field SFBool b TRUE }"
        )
    )
    data = etree.tostring(root)
    assert b"<![CDATA[javascript: function f(v) { a = 1 < 2; }]]>" in data
    script = root.find("Scene/Script")
    assert [f.get("name") for f in script.findall("field")] == ["f", "b"]
    assert script.findall("field")[1].get("value") == "true"


def test_routes_use_x3d_ids_and_names():
    scene = scene_of("DEF a:b Switch { } DEF S Switch { } ROUTE a:b.choice_changed TO S.set_choice")
    route = scene.find("ROUTE")
    assert route.attrib == {
        "fromNode": "a_x003A_b",
        "fromField": "children_changed",
        "toNode": "S",
        "toField": "set_children",
    }


def test_defaults_x3d_changed_are_written_as_vrml97_means_them():
    scene = scene_of(
        "NavigationInfo { headlight FALSE } SpotLight { beamWidth 0.5 }"
        " Shape { geometry ElevationGrid { } }"
    )
    assert scene.find("NavigationInfo").get("type") == '"WALK" "ANY"'
    light = scene.find("SpotLight")
    assert (light.get("beamWidth"), light.get("cutOffAngle")) == ("0.5", "0.785398")
    grid = scene.find("Shape/ElevationGrid")
    assert (grid.get("xDimension"), grid.get("zDimension"), grid.get("height")) == ("0", "0", "")


def test_no_default_is_added_to_a_field_an_is_sets():
    root, _ = x3d("PROTO P [ exposedField MFString t [ ] ] { NavigationInfo { type IS t } } P { }")
    assert root.find(".//ProtoBody/NavigationInfo").get("type") is None


def test_the_changed_defaults_are_the_ones_the_tables_disagree_on():
    """``CHANGED_DEFAULTS`` against the VRML97 and X3D 3.3 field tables (values within 0.1%
    are the same default written to other precisions: Viewpoint's pi/4 as 0.7854)."""
    found = {}
    for name, spec in BUILTIN_NODES.items():
        for field, item in spec.fields.items():
            theirs = x3d_fields().get(name, {}).get(field)
            if theirs is None or item.is_event or item.type in ("SFNode", "MFNode"):
                continue
            ours = spec.default(field, read_value)
            x3d_default = decode(theirs.default, FIELD_TYPES[item.type])
            if FIELD_TYPES[item.type].kind in ("string", "bool", "image"):
                same = ours == x3d_default
            else:
                a, b = np.asarray(ours, dtype=float), np.asarray(x3d_default, dtype=float)
                same = a.shape == b.shape and np.allclose(a, b, rtol=1e-3, atol=0)
            if not same:
                found.setdefault(name, []).append(field)
    assert {k: tuple(sorted(v)) for k, v in found.items()} == CHANGED_DEFAULTS


def test_out_of_range_values_are_clamped_with_a_located_warning():
    scene_root, found = x3d("\nPointLight { intensity 2.5 color 1.5 0 0 }")
    light = scene_root.find("Scene/PointLight")
    assert (light.get("intensity"), light.get("color")) == ("1", "1 0 0")
    assert found == ["<string>:3:1: X101", "<string>:3:1: X101"]


def test_values_at_or_past_an_exclusive_bound_are_clamped_just_inside_it(schema):
    """X3D 3.3 wants radii and heights above 0 (minExclusive), a field of view below pi: a
    value at or past such a bound (an infinite one too) becomes the nearest single-precision
    float inside it, with X101 as for the inclusive bounds, and the text written reads back
    inside the range in single precision (what the schema's xs:float compares)."""
    root, found = x3d(
        "Shape { geometry Cylinder { radius -1 } }\n"
        "Shape { geometry Sphere { radius 0 } }\n"
        "Shape { geometry Cone { bottomRadius -1 height 0 } }\n"
        "Shape { geometry Cylinder { radius -1e400 height 1e-46 } }\n"
        "Viewpoint { fieldOfView 3.1416 } SpotLight { beamWidth 0 }\n"
        "Shape { geometry Sphere { radius 0.5 } }"
    )
    smallest = np.nextafter(np.float32(0), np.float32(1))
    cylinder, sphere, cone, infinite, small = root.findall("Scene/Shape/*")
    written = [
        cylinder.get("radius"),
        sphere.get("radius"),
        cone.get("bottomRadius"),
        cone.get("height"),
        infinite.get("radius"),
        infinite.get("height"),
        root.find("Scene/SpotLight").get("beamWidth"),
    ]
    assert {np.float32(text) for text in written} == {smallest}
    view = np.float32(root.find("Scene/Viewpoint").get("fieldOfView"))
    assert view == np.nextafter(np.float32(3.1416), np.float32(0)) and view < np.float32(3.1416)
    assert small.get("radius") == "0.5"
    assert found == [
        "<string>:2:18: X101",
        "<string>:3:18: X101",
        "<string>:4:18: X101",
        "<string>:4:18: X101",
        "<string>:5:18: X101",
        "<string>:5:18: X101",
        "<string>:6:1: X101",
        "<string>:6:34: X101",
    ]
    assert validation_errors(schema, root) == []


def test_an_exclusive_bound_is_shown_open_in_the_warning():
    _, found = to_x3d(vrmltools.parse("#VRML V2.0 utf8\nShape { geometry Sphere { radius 0 } }"))
    (warning,) = found
    assert "Sphere.radius: 1 value outside X3D 3.3's range (0, 3.40282e+38] clamped" in str(warning)


def test_times_are_doubles_and_only_infinite_ones_are_clamped():
    scene_root, found = x3d("TimeSensor { cycleInterval 1e39 stopTime 1e400 }")
    sensor = scene_root.find("Scene/TimeSensor")
    assert sensor.get("cycleInterval") == "1e+39"  # past single precision, a double still
    assert sensor.get("stopTime") == "1.7976931348623157e+308"
    assert [f.split()[-1] for f in found] == ["X101"]


def test_a_kept_value_of_another_kind_than_x3d_field_is_dropped(schema):
    """The VRML97 NURBS amendment gave NurbsCurve.controlPoint numbers; X3D 3.3 a node.
    Written as attribute text it failed the schema and cut tovrmlx3d's reading short."""
    text = (
        "Shape { geometry NurbsCurve { order 3 controlPoint [ -5 0 2, 0 5 2, 5 0 2 ]\n"
        "  knot [ 0 0 0 1 1 1 ] } }\nShape { geometry Box { } }"
    )
    root, found = x3d(text)
    curve = root.find("Scene/Shape/NurbsCurve")
    assert curve.get("controlPoint") is None and curve.get("order") == "3"
    assert "<string>:2:18: X104" in found
    assert not validation_errors(schema, root)


def test_nodes_x3d_lacks_are_dropped_with_a_warning():
    scene_root, found = x3d("Group { children [ Zork { } ] }")
    assert len(scene_root.find("Scene/Group")) == 0
    assert found == ["<string>:2:20: X103"]


def test_a_node_of_the_wrong_class_for_its_place_is_dropped_and_its_def_moves_to_a_use(schema):
    text = (
        "Transform { children DEF M Material { } }\n"
        "Shape { appearance Appearance { material USE M } geometry Shape { } }\nSphere { }"
    )
    root, found = x3d(text)
    assert found == ["<string>:2:26: X107", "<string>:3:59: X107", "<string>:4:1: X107"]
    assert root.find("Scene/Shape/Appearance/Material").get("DEF") == "M"
    assert not validation_errors(schema, root)


def test_body_statements_where_x3d_takes_none_move_to_the_nearest_holder(schema):
    """VRML97 takes a ROUTE or PROTO in any node body; X3D only among the children of a
    Scene, ProtoBody or grouping node.  The others wait in the nearest of those: PROTOs
    before the child they came from, ROUTEs at its end (tovrmlx3d drops a ROUTE inside
    a ProtoInstance, and one before the DEFs it names)."""
    root, found = x3d(
        "DEF TS TimeSensor { loop TRUE }\n"
        "PROTO P [ exposedField SFVec3f t 0 0 0 ] { Transform { translation IS t } }\n"
        "DEF PI PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 1 1 ] }\n"
        "DEF A P { ROUTE PI.value_changed TO A.set_t }\n"
        "DEF S Shape { PROTO G [ ] { Box { } } geometry G { }\n"
        "  ROUTE TS.fraction_changed TO PI.set_fraction }\n"
        "DEF M Material { ROUTE TS.cycleTime TO TS.set_startTime }\n"
        "DEF T Transform { ROUTE TS.cycleTime TO TS.set_stopTime }\n"
    )
    scene = root.find("Scene")
    tags = [(e.tag, e.get("DEF") or e.get("name") or e.get("toField")) for e in scene]
    assert tags == [
        ("TimeSensor", "TS"),
        ("ProtoDeclare", "P"),
        ("PositionInterpolator", "PI"),
        ("ProtoInstance", "A"),
        ("ProtoDeclare", "G"),
        ("Shape", "S"),
        ("Transform", "T"),
        ("ROUTE", "set_t"),
        ("ROUTE", "set_fraction"),
        ("ROUTE", "set_startTime"),  # out of the Material X3D drops (X107)
    ]
    assert scene.find("Transform/ROUTE").get("toField") == "set_stopTime"  # a group holds it
    assert found == ["<string>:8:5: X107"]
    assert not validation_errors(schema, root)


def test_a_moved_proto_stays_after_the_protos_it_uses_in_its_group():
    root, _ = x3d(
        "Group { PROTO A [ ] { Box { } }\n"
        "  children [ Shape { PROTO B [ ] { A { } } geometry B { } } ] }"
    )
    group = root.find("Scene/Group")
    assert [(e.tag, e.get("name")) for e in group] == [
        ("ProtoDeclare", "A"),
        ("ProtoDeclare", "B"),
        ("Shape", None),
    ]


def test_a_route_in_a_dropped_subtree_is_written_once_after_its_nodes():
    """The ROUTE in G's body: G is written where it is USEd (its DEF moves there), before
    or after the dropped node that holds it."""
    before = (
        "DEF TS TimeSensor { }\n"
        "DEF G Group { children [ DEF T TimeSensor { } ] ROUTE TS.cycleTime TO T.set_startTime }\n"
        "Group { children [ Zork { children [ USE G ] } ] }"
    )
    after = (
        "DEF TS TimeSensor { }\nGroup { children [ Zork { children [ DEF G Group {\n"
        "  children [ DEF T TimeSensor { } ] ROUTE TS.cycleTime TO T.set_startTime } ] } ] }\n"
        "Transform { children USE G }"
    )
    for text in (before, after):
        root, _ = x3d(text)
        (route,) = root.iter("ROUTE")
        assert route.getparent().get("DEF") == "G"  # in G's Group, after T


def test_only_metadata_nodes_go_in_a_metadata_field(schema):
    """VRML97 has no metadata field, so no node class guards it: a Group there (kept as
    written, V302) would fail the schema; a Metadata node stays."""
    root, found = x3d(
        "Transform { metadata Group { } }\nTransform { metadata MetadataFloat { value 1 } }"
    )
    first, second = root.findall("Scene/Transform")
    assert len(first) == 0 and second[0].tag == "MetadataFloat"
    assert found == ["<string>:2:22: X107"]
    assert not validation_errors(schema, root)


def test_head_keeps_comments_and_world_info():
    root, _ = to_x3d(vrmltools.parse('#VRML V2.0 utf8\n# made by hand\nWorldInfo { title "T" }'))
    metas = [(m.get("name"), m.get("content")) for m in root.iter("meta")]
    assert metas == [("comment", " made by hand"), ("title", "T")]


@pytest.mark.parametrize(
    ("needed", "profile", "extra"),
    [
        ({"Grouping": 1, "Shape": 1}, "Interchange", []),
        ({"PointingDeviceSensor": 1}, "Interactive", []),
        ({"Scripting": 1, "Core": 2}, "Immersive", []),
        ({"H-Anim": 1, "Grouping": 1}, "Interchange", [("H-Anim", 1)]),
    ],
)
def test_smallest_profile_plus_components(needed, profile, extra):
    assert choose_profile(needed) == (profile, extra)


def test_shorten_keeps_a_valid_prefix_of_long_numeric_lists():
    tuples = ", ".join(["0.1 0.2 0.3"] * 10_000)
    cut = shorten(tuples, 1000)
    assert len(cut) <= 1000 and all(len(t.split()) == 3 for t in cut.split(", "))
    flat = " ".join(["1"] * 10_000)
    assert len(shorten(flat, 1000).split()) % 12 == 0
    assert shorten("short") == "short"


@pytest.mark.parametrize("entry", FILES + X3D_FILES, ids=ids(FILES + X3D_FILES))
def test_corpus_world_as_x3d_validates_against_the_schema(entry, schema):
    scene = vrmltools.load(entry.path)
    data, _ = dump_x3d(scene)
    root = etree.fromstring(data, etree.XMLParser(huge_tree=True))
    assert validation_errors(schema, root) == []
    assert dangling_references(root) == []
