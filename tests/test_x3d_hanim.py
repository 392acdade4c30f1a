"""--hanim x3d: H-Anim 1.1 PROTO humanoids as X3D HAnimHumanoid/Joint/Segment/Site, with the
version X3D 3.3 admits; the corpus humanoids validate, and tovrmlx3d counts the same nodes."""

from __future__ import annotations

from collections import Counter
from importlib.resources import files

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree
from oracle import TOVRMLX3D
from test_differential import compare, oracle, ours, unknown_to_tovrmlx3d
from x3d_helpers import as_written, comparable
from x3d_schema import dangling_references, required_schema, validation_errors

import vrmltools
from corpus import entries, ids
from vrmltools.model.plain import to_plain
from vrmltools.x3d.tables import HANIM_NODES
from vrmltools.x3d.writer import X3dWriter, serialize, to_x3d

HANIM = [e for e in entries() if e.category == "hanim" and e.dialect == "vrml97"]
PROTOS = """#VRML V2.0 utf8
PROTO Humanoid [ exposedField SFString version "1.1" exposedField MFNode humanoidBody [ ]
  exposedField MFNode joints [ ] exposedField MFNode viewpoints [ ] ] { Group { children IS humanoidBody } }
PROTO Joint [ exposedField SFString name "" exposedField MFNode children [ ]
  exposedField SFRotation rotation 0 0 1 0 ] { Transform { children IS children rotation IS rotation } }
PROTO Segment [ exposedField SFString name "" exposedField MFNode children [ ] ] { Group { children IS children } }
"""
WORLD = (
    PROTOS
    + """DEF H Humanoid { version "1.1"
  humanoidBody [ DEF R Joint { name "HumanoidRoot" children [ Segment { name "sacrum" } ] } ]
  joints [ USE R ] viewpoints [ Viewpoint { } ] }
DEF O OrientationInterpolator { }
ROUTE O.value_changed TO R.set_rotation
"""
)


@pytest.fixture(scope="module")
def schema() -> etree.XMLSchema:
    return required_schema()


def test_humanoid_becomes_x3d_hanim_nodes():
    root, found = to_x3d(vrmltools.parse(WORLD), hanim="x3d")
    humanoid = root.find("Scene/HAnimHumanoid")
    assert humanoid.get("version") == "1.0"  # H-Anim 1.1 is ISO 19774:2006, X3D's "1.0"
    joint = humanoid.find("HAnimJoint")
    assert (joint.get("DEF"), joint.get("containerField")) == ("R", "skeleton")
    assert joint.find("HAnimSegment").get("name") == "sacrum"
    use = humanoid.findall("HAnimJoint")[1]
    assert (use.get("USE"), use.get("containerField")) == ("R", "joints")
    site = humanoid.find("HAnimSite")  # X3D takes a humanoid's viewpoints in Sites
    assert site.get("containerField") == "viewpoints" and site.find("Viewpoint") is not None
    assert humanoid.find("Viewpoint") is None and found == []
    assert root.find("head/component").attrib == {"name": "H-Anim", "level": "1"}
    assert root.find("Scene/ROUTE").get("toField") == "set_rotation"


def test_a_viewpoint_keeps_its_def_in_a_site_and_other_nodes_there_are_dropped():
    world = PROTOS + "DEF H Humanoid { viewpoints [ DEF Front Viewpoint { } Group { } ] }"
    root, found = to_x3d(vrmltools.parse(world), hanim="x3d")
    (site,) = root.findall("Scene/HAnimHumanoid/HAnimSite")
    assert site.get("name") == "Front_view" and site.find("Viewpoint").get("DEF") == "Front"
    assert [d.code for d in found] == ["X107"]  # the Group: X3D has no place for it


def test_routes_and_is_name_the_x3d_humanoid_field():
    """humanoidBody is HAnimHumanoid's skeleton in ROUTEs and IS connections too."""
    world = (
        PROTOS
        + """PROTO Robot [ exposedField MFNode body [ ] ] { Humanoid { humanoidBody IS body } }
Robot { }
DEF H Humanoid { }
DEF G Group { }
ROUTE G.children_changed TO H.set_humanoidBody
"""
    )
    root, _ = to_x3d(vrmltools.parse(world), hanim="x3d")
    connect = root.find(".//ProtoBody/HAnimHumanoid/IS/connect")
    assert connect is not None and connect.get("nodeField") == "skeleton"
    route = root.find("Scene/ROUTE")
    assert route is not None and route.get("toField") == "set_skeleton"


def test_by_default_humanoids_stay_proto_instances():
    root, _ = to_x3d(vrmltools.parse(WORLD))
    assert root.find("Scene/ProtoInstance").get("name") == "Humanoid"


@pytest.mark.parametrize("entry", HANIM, ids=ids(HANIM))
def test_corpus_humanoids_as_x3d_hanim_validate(entry, schema):
    root, _ = to_x3d(vrmltools.load(entry.path), hanim="x3d")
    assert validation_errors(schema, root) == []
    assert dangling_references(root) == []


@pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d (Debian view3dscene) not installed")
@pytest.mark.parametrize("entry", HANIM, ids=ids(HANIM))
def test_tovrmlx3d_counts_the_hanim_nodes(entry, tmp_path):
    scene = vrmltools.load(entry.path)
    writer = X3dWriter(scene.filename, hanim="x3d")
    out = tmp_path / "humanoid.x3d"
    out.write_bytes(serialize(writer.document(scene)))
    theirs = oracle(out)
    mine = ours(as_written(scene, writer), unknown_to_tovrmlx3d(theirs))
    mine.node_counts = Counter({HANIM_NODES.get(k, k): v for k, v in mine.node_counts.items()})
    mine.node_counts["HAnimSite"] += len(writer.site_viewpoints)  # each in a Site of its own
    mine.node_counts = +mine.node_counts  # no zero counts
    compare(theirs, mine)


def test_x3d_hanim_nodes_read_back_as_the_humanoid_they_were():
    """``x3d --hanim x3d`` and back: the H-Anim 1.1 PROTO instances again, the same joints,
    names and animation, and a humanoid the checker finds (X3D "1.0" is H-Anim 1.1)."""
    from vrmltools.anim.diff import diff_scenes
    from vrmltools.hanim import check_humanoids
    from vrmltools.hanim.figure import figure_text
    from vrmltools.x3d.reader import read_x3d
    from vrmltools.x3d.writer import dump_x3d

    animation = (
        "DEF Clock TimeSensor { loop TRUE }\n"
        "DEF Swing OrientationInterpolator { key [ 0 1 ] keyValue [ 1 0 0 0, 1 0 0 1 ] }\n"
        "ROUTE Clock.fraction_changed TO Swing.set_fraction\n"
        "ROUTE Swing.value_changed TO hanim_l_elbow.set_rotation\n"
    )
    original = vrmltools.parse(figure_text(1) + animation)
    data, _ = dump_x3d(original, hanim="x3d")
    assert b"<HAnimJoint" in data and b"<ProtoInstance" not in data
    again = read_x3d(data)
    (report,) = check_humanoids(again).humanoids
    assert report.conformant and report.version == "1.1" and report.animated
    humanoid = again.defs["hanim_synthetic"]
    assert humanoid.type == "Humanoid" and humanoid["humanoidBody"][0]["name"] == "HumanoidRoot"
    assert diff_scenes(original, again).passed
    # the Viewpoint the writer wrapped in a Site (X3D takes Sites there) is unwrapped
    assert [(v.type, v.name) for v in humanoid["viewpoints"]] == [("Viewpoint", "Front")]
    assert check_humanoids(again).diagnostics == check_humanoids(original).diagnostics == []


def test_an_x3d_humanoid_without_protos_gets_the_h_anim_1_1_ones():
    from vrmltools.hanim import check_humanoids
    from vrmltools.x3d.reader import read_x3d

    scene = read_x3d(
        b'<X3D><Scene><HAnimHumanoid DEF="H" name="h" version="2.0">'
        b'<HAnimJoint DEF="R" name="HumanoidRoot" containerField="skeleton" center="0 1 0"/>'
        b'<HAnimJoint USE="R" containerField="joints"/></HAnimHumanoid></Scene></X3D>'
    )
    assert [s.name for s in scene.protos] == ["Humanoid", "Joint"]
    assert scene.defs["H"]["version"] == "2.0"  # 19774:2019 stays what it is
    assert scene.defs["H"]["humanoidBody"] == [scene.defs["R"]]
    (humanoid,) = check_humanoids(scene).humanoids
    assert [p.name for p in humanoid.humanoid.of_role("Joint")] == ["HumanoidRoot"]


def test_a_200x_humanoid_proto_keeps_its_own_skeleton_field():
    """Only the H-Anim 1.1 node's humanoidBody is X3D's skeleton: a PROTO that has a field
    skeleton itself (the 200x interface) keeps it, in ROUTEs too."""
    from vrmltools.x3d.reader import read_x3d

    scene = read_x3d(
        b'<X3D><Scene><ProtoDeclare name="Humanoid"><ProtoInterface>'
        b'<field name="skeleton" type="MFNode" accessType="inputOutput"/>'
        b'<field name="joints" type="MFNode" accessType="inputOutput"/></ProtoInterface>'
        b"<ProtoBody><Group><IS><connect nodeField='children' protoField='skeleton'/></IS>"
        b"</Group></ProtoBody></ProtoDeclare>"
        b'<ProtoInstance name="Humanoid" DEF="H"/><Group DEF="G"/>'
        b'<ROUTE fromNode="G" fromField="children_changed" toNode="H" toField="set_skeleton"/>'
        b"</Scene></X3D>"
    )
    (route,) = scene.routes
    assert route.target_field == "set_skeleton" and not scene.diagnostics


def test_an_x3d_joints_skin_fields_are_said_to_be_a_later_version():
    """X3D HAnimJoint's skinCoordIndex has no place in the 1.1 Joint it is read as: kept
    (X121), and the checker says it is a 200x field (H107), once however many joints."""
    from vrmltools.hanim import check_humanoids
    from vrmltools.hanim.figure import figure_text
    from vrmltools.x3d.reader import read_x3d
    from vrmltools.x3d.writer import dump_x3d

    data, _ = dump_x3d(vrmltools.parse(figure_text(1)), hanim="x3d")
    skinned = data.replace(b"<HAnimJoint DEF=", b'<HAnimJoint skinCoordIndex="0 1" DEF=')
    report = check_humanoids(read_x3d(skinned))
    (later,) = [d for d in report.diagnostics if d.code == "H107"]
    assert "skinCoordIndex is an H-Anim 200x field (skinning), set here" in later.message


@pytest.mark.parametrize(("document", "version"), [("3.3", "1.1"), ("4.0", "2.0")])
def test_an_x3d_humanoid_without_a_version_has_its_schemas_default(document, version):
    """X3D 3's schema gives HAnimHumanoid version "1.0" (ISO 19774:2006, H-Anim 1.1 here),
    X3D 4's "2.0"; not the 1.1 PROTO's default."""
    from vrmltools.hanim import check_humanoids
    from vrmltools.x3d.reader import read_x3d

    data = (
        f'<X3D profile="Immersive" version="{document}"><Scene>'
        '<HAnimHumanoid DEF="H" name="h"><HAnimJoint DEF="R" name="HumanoidRoot" '
        'containerField="skeleton"/><HAnimJoint USE="R" containerField="joints"/>'
        "</HAnimHumanoid></Scene></X3D>"
    ).encode()
    (report,) = check_humanoids(read_x3d(data)).humanoids
    assert report.version == version
    assert ("H110" in {d.code for d in report.diagnostics}) is (version != "1.1")


def test_an_authored_viewpoint_site_is_kept_as_a_site():
    """Only the writer's wrapper (named after the Viewpoint's DEF plus _view) is unwrapped;
    a Site of the author's own, named otherwise, stays a Site."""
    from vrmltools.x3d.reader import read_x3d

    data = (
        b'<X3D profile="Immersive" version="3.3"><Scene><HAnimHumanoid DEF="H" name="h">'
        b'<HAnimSite name="l_eye_view" containerField="viewpoints"><Viewpoint DEF="V"/>'
        b"</HAnimSite></HAnimHumanoid></Scene></X3D>"
    )
    (site,) = read_x3d(data).defs["H"]["viewpoints"]
    assert (site.type, site["name"]) == ("Site", "l_eye_view")


# --- what X3D 3.3's H-Anim nodes cannot hold as written -------------------------------------

LIBRARY = files("vrmltools.mocap").joinpath("hanim_protos.wrl").read_text(encoding="utf-8")
DISPLACER = (
    'PROTO Displacer [ exposedField SFString name "" exposedField MFInt32 coordIndex [ ]\n'
    "  exposedField MFVec3f displacements [ ] ] { Group { } }\n"
)
LINE = LIBRARY.count("\n") + 1  # the first line after the declarations


def hanim_x3d(body: str, schema: etree.XMLSchema, protos: str = LIBRARY):
    """``body`` after the H-Anim 1.1 PROTOs, written with --hanim x3d: the root, the
    warnings as ``line:col: code`` (lines counted from ``body``'s first) with their
    messages, and the read-back scene, after checking the output is schema-valid and
    reads back as the scene less what the writer said it changed (a Humanoid in ``body``
    says its version: X3D's default reads back as H-Anim 1.1's "1.1")."""
    from vrmltools.x3d.reader import read_x3d

    offset = protos.count("\n")
    scene = vrmltools.parse(protos + body)
    writer = X3dWriter(scene.filename, hanim="x3d")
    root = writer.document(scene)
    assert validation_errors(schema, root) == []
    assert dangling_references(root) == []
    found = [
        (f"{d.location.line - offset}:{d.location.column}: {d.code}", d.message)
        for d in writer.diagnostics
    ]
    again = read_x3d(serialize(root))
    assert to_plain(comparable(again)) == to_plain(comparable(as_written(scene, writer)))
    return root, found, again


def test_names_that_are_no_nmtoken_are_made_one_and_said_so(schema):
    """X3D 3.3 types every H-Anim node's name xs:NMTOKEN: no space, no empty string.  A name
    with spaces has them written ``_`` (X101, the change recorded as a clamp: it is not
    undone on reading); an empty name is left out, X3D's default being the empty name."""
    root, found, again = hanim_x3d(
        'DEF HR Joint { name "HumanoidRoot" }\n'
        'Humanoid { version "1.1" name "my guy" humanoidBody [ USE HR ] joints [ USE HR ] }\n'
        'Humanoid { version "1.1" name "" }\n'
        'Humanoid { version "1.1" humanoidBody [ DEF R2 Joint { name "Humanoid Root" } ] joints [ USE R2 ] }\n'
        'Humanoid { version "1.1" name " a|b " }',
        schema,
    )
    humanoids = root.findall("Scene/HAnimHumanoid")
    assert [h.get("name") for h in humanoids] == ["my_guy", None, None, "a_b"]
    assert humanoids[2].find("HAnimJoint").get("name") == "Humanoid_Root"
    assert found == [
        ("2:1: X108", "HAnimHumanoid.name 'my guy' is no XML NMTOKEN; written 'my_guy'"),
        (
            "4:45: X108",
            "HAnimJoint.name 'Humanoid Root' is no XML NMTOKEN; written 'Humanoid_Root'",
        ),
        ("5:1: X108", "HAnimHumanoid.name ' a|b ' is no XML NMTOKEN; written 'a_b'"),
    ]  # the empty name: left out, no warning (X3D's default is the same)
    assert again.defs["R2"]["name"] == "Humanoid_Root"


def test_a_joint_listed_in_sites_is_left_out_of_that_list(schema):
    """X3D's sites take HAnimSites (an HAnimJoint's containerField may not be sites); a USE
    of the Joint cannot be written as anything else, so that item goes, with X107."""
    root, found, _ = hanim_x3d(
        'DEF HR Joint { name "HumanoidRoot" }\n'
        'Humanoid { version "1.1" humanoidBody [ USE HR ] joints [ USE HR ] sites [ USE HR ] }',
        schema,
    )
    humanoid = root.find("Scene/HAnimHumanoid")
    assert [e.get("containerField") for e in humanoid] == ["skeleton", "joints"]
    assert found == [("1:5: X107", "X3D 3.3 allows no HAnimJoint in HAnimHumanoid.sites; dropped")]


def test_a_joint_first_written_in_sites_goes_to_the_skeleton():
    """Left out of the wrong list at its DEF, the Joint is written (DEF) in the skeleton."""
    root, found = to_x3d(
        vrmltools.parse(
            LIBRARY
            + 'Humanoid { version "1.1" sites [ DEF HR Joint { name "HumanoidRoot" } ] humanoidBody [ USE HR ] }'
        ),
        hanim="x3d",
    )
    (joint,) = root.find("Scene/HAnimHumanoid")
    assert (joint.get("DEF"), joint.get("containerField"), joint.get("name")) == (
        "HR",
        "skeleton",
        "HumanoidRoot",
    )
    assert [d.code for d in found] == ["X107"]


def test_a_humanoid_in_a_joint_stays_a_proto_instance(schema):
    """X3D 3.3's HAnimJoint takes only HAnimJoints and HAnimSegments (and ProtoInstances):
    a humanoid riding on a joint is kept, as the Humanoid PROTO instance it is (X109 says
    so), its own joints X3D nodes still; it reads back as it was."""
    root, found, again = hanim_x3d(
        'Humanoid { version "1.1" humanoidBody [ DEF HR Joint { name "HumanoidRoot" children [\n'
        '  DEF Rider Humanoid { version "1.1" name "rider" humanoidBody [ DEF R2 Joint { name "HumanoidRoot" } ]\n'
        "    joints [ USE R2 ] } ] } ] joints [ USE HR ] }",
        schema,
    )
    (rider,) = root.find("Scene/HAnimHumanoid/HAnimJoint")
    assert (rider.tag, rider.get("name"), rider.get("DEF")) == (
        "ProtoInstance",
        "Humanoid",
        "Rider",
    )
    assert rider.find("fieldValue[@name='humanoidBody']/HAnimJoint").get("DEF") == "R2"
    assert found == [
        (
            "2:7: X109",
            "X3D 3.3 allows no HAnimHumanoid in HAnimJoint.children; kept as a Humanoid "
            "ProtoInstance",
        )
    ]
    assert again.defs["HR"]["children"] == [again.defs["Rider"]]
    assert again.defs["Rider"].type == "Humanoid"


def test_a_site_in_a_joint_stays_a_proto_instance_and_is_left_out_of_the_lists(schema):
    """H-Anim 1.1 puts Sites in Segments; one in a Joint is kept as a Site PROTO instance,
    which the humanoid's sites and viewpoints (HAnimSites only) cannot list."""
    root, found, _ = hanim_x3d(
        'Humanoid { version "1.1" humanoidBody [ DEF HR Joint { name "HumanoidRoot"\n'
        '  children [ DEF Tip Site { name "x_tip" } ] } ] joints [ USE HR ] sites [ USE Tip ] }',
        schema,
    )
    assert root.find("Scene/HAnimHumanoid/HAnimJoint/ProtoInstance").get("DEF") == "Tip"
    assert [code for code, _ in found] == ["2:18: X109", "2:18: X107"]
    assert "kept as a Site ProtoInstance" in found[0][1]
    assert found[1][1] == "X3D 3.3 allows no Site in HAnimHumanoid.sites; dropped"


def test_a_segments_coord_is_dropped_and_its_def_moves_to_the_geometry(schema):
    """The X3D 3.3 schema has no place for HAnimSegment.coord: the Coordinate is dropped
    there (X107), and written, DEF and all, where the Segment's geometry USEs it."""
    root, found, _ = hanim_x3d(
        'Humanoid { version "1.1" humanoidBody [ DEF HR Joint { name "HumanoidRoot" children [\n'
        '  DEF S Segment { name "sacrum" coord DEF C Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }\n'
        "    children [ Shape { geometry IndexedFaceSet { coord USE C coordIndex [ 0 1 2 ] } } ] }\n"
        "  ] } ] joints [ USE HR ] segments [ USE S ] }\n"
        "Shape { geometry Box { } }",
        schema,
    )
    segment = root.find("Scene/HAnimHumanoid/HAnimJoint/HAnimSegment")
    assert segment.find("Coordinate") is None
    assert segment.find("Shape/IndexedFaceSet/Coordinate").get("DEF") == "C"
    assert found == [("2:43: X107", "X3D 3.3 allows no Coordinate in HAnimSegment.coord; dropped")]


def test_a_segments_displacers_follow_its_children_and_routes(schema):
    """The schema's HAnimSegment takes its HAnimDisplacers after all else, whatever the
    order of the fields; a Displacer where X3D takes no HAnimDisplacer (it is no child
    node) stays a PROTO instance."""
    root, found, _ = hanim_x3d(
        "DEF T TimeSensor { }\n"
        'DEF S Segment { displacers [ Displacer { name "d" } ] children [ Shape { } ]\n'
        "  ROUTE T.cycleTime TO T.set_startTime }\n"
        'Group { children [ Displacer { name "e" } ] }',
        schema,
        protos=LIBRARY + DISPLACER,
    )
    segment = root.find("Scene/HAnimSegment")
    assert [e.tag for e in segment] == ["Shape", "ROUTE", "HAnimDisplacer"]
    assert root.find("Scene/Group/ProtoInstance").get("name") == "Displacer"
    assert [code for code, _ in found] == ["4:20: X109"]


def test_a_viewpoint_site_is_named_by_an_nmtoken_and_still_read_back_as_the_viewpoint(schema):
    root, found, again = hanim_x3d(
        'DEF H Humanoid { version "1.1" viewpoints [ DEF Front|Left Viewpoint { } ] }', schema
    )
    assert root.find("Scene/HAnimHumanoid/HAnimSite").get("name") == "Front_Left_view"
    assert found == []
    assert [v.type for v in again.defs["H"]["viewpoints"]] == ["Viewpoint"]


def test_hanim_values_are_clamped_as_every_nodes_are(schema):
    """An X3D H-Anim node's numbers keep X3D's ranges too: a Segment's mass is not negative,
    a Joint's center finite (X101)."""
    root, found, _ = hanim_x3d(
        'Segment { name "s" mass -1 }\nJoint { name "j" center 1e400 0 0 }', schema
    )
    assert root.find("Scene/HAnimSegment").get("mass") == "0"
    assert root.find("Scene/HAnimJoint").get("center") == "3.4028234663852886e+38 0 0"
    assert [code for code, _ in found] == ["1:1: X101", "2:1: X101"]


_KINDS = ["Humanoid", "Joint", "Segment", "Site", "Displacer", "Group", "Shape", "Coordinate"]
_FIELDS = {
    "Humanoid": ["humanoidBody", "joints", "segments", "sites", "viewpoints"],
    "Joint": ["children"],
    "Segment": ["children", "coord", "displacers"],
    "Site": ["children"],
    "Group": ["children"],
}
_NAMES = ["HumanoidRoot", "Humanoid Root", "", "my guy", "a|b", "é", " x "]


@st.composite
def _bodies(draw: st.DrawFn, depth: int = 0, defs: list[str] | None = None) -> str:
    """A node of H-Anim and other nodes nested any which way, with DEFs and USEs."""
    defs = [] if defs is None else defs
    if defs and draw(st.booleans()) and draw(st.booleans()):
        return "USE " + draw(st.sampled_from(defs))
    kind = draw(st.sampled_from(_KINDS))
    parts = []
    if kind in ("Humanoid", "Joint", "Segment", "Site", "Displacer"):
        parts.append(f'name "{draw(st.sampled_from(_NAMES))}"')
    for name in _FIELDS.get(kind, []) if depth < 3 else []:
        if not draw(st.booleans()):
            continue
        if name == "coord":
            parts.append(f"coord {draw(_bodies(depth + 1, defs))}")
        else:
            items = draw(st.lists(_bodies(depth + 1, defs), max_size=2))
            parts.append(f"{name} [ {' '.join(items)} ]")
    label = f"N{len(defs)}_{depth}_{draw(st.integers(0, 10**6))}"
    defs.append(label)
    return f"DEF {label} {kind} {{ {' '.join(parts)} }}"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_bodies(), min_size=1, max_size=2))
def test_any_nesting_of_hanim_nodes_writes_schema_valid_x3d(schema, bodies):
    """Whatever holds what, --hanim x3d output validates and names only DEFs it wrote."""
    try:
        scene = vrmltools.parse(LIBRARY + DISPLACER + "\n".join(bodies))
    except vrmltools.VrmlError:
        return  # (a DEF name drawn twice in one USE scope ...)
    root, _ = to_x3d(scene, hanim="x3d")
    assert validation_errors(schema, root) == []
    assert dangling_references(root) == []


def test_geometry_hung_on_a_joint_is_kept_in_a_segment_of_its_own(schema):
    """X3D's HAnimJoint holds only Joints, Segments and Sites, but H-Anim 1.0 files and
    some exporters hang Shapes on the Joints themselves: each such child goes in an
    unnamed HAnimSegment (X109), so it is still drawn, and the output validates."""
    world = LIBRARY + (
        'DEF HR Joint { name "HumanoidRoot" children [\n'
        "  Shape { geometry Box { size 1 2 3 } } DEF T Transform { } ] }\n"
        "Humanoid { humanoidBody [ USE HR ] joints [ USE HR ] }"
    )
    writer = X3dWriter(None, hanim="x3d")
    root = writer.document(vrmltools.parse(world))
    assert validation_errors(schema, root) == []
    joint = root.find("Scene/HAnimJoint")
    assert [e.tag for e in joint] == ["HAnimSegment", "HAnimSegment"]
    assert joint.find("HAnimSegment/Shape/Box").get("size") == "1 2 3"
    assert joint.find("HAnimSegment/Transform").get("DEF") == "T"
    said = [d.message for d in writer.diagnostics if d.code == "X109"]
    assert said == [
        "X3D 3.3 allows no Shape in HAnimJoint.children; wrapped in an HAnimSegment",
        "X3D 3.3 allows no Transform in HAnimJoint.children; wrapped in an HAnimSegment",
    ]
