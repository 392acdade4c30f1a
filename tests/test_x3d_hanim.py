"""--hanim x3d: H-Anim 1.1 PROTO humanoids as X3D HAnimHumanoid/Joint/Segment/Site, with the
version X3D 3.3 admits; the corpus humanoids validate, and tovrmlx3d counts the same nodes."""

from __future__ import annotations

from collections import Counter

import pytest
from lxml import etree
from oracle import TOVRMLX3D
from test_differential import compare, oracle, ours, unknown_to_tovrmlx3d
from x3d_helpers import as_written
from x3d_schema import dangling_references, load_schema, validation_errors

import vrmltools
from corpus import entries, ids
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
    loaded = load_schema()
    if loaded is None:
        pytest.skip("../shared/x3d-schema is absent")
    return loaded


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
