"""Reading X3D XML: safe on hostile input, the same scene model as VRML97, and
VRML97 -> X3D -> VRML97 through our own reader is a semantic round trip over the corpus."""

from __future__ import annotations

import gzip
from xml.sax.saxutils import quoteattr

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree
from x3d_helpers import as_written, comparable

import vrmltools
import vrmltools.cli
from corpus import entries, ids, vrml97_files
from vrmltools.errors import VrmlError
from vrmltools.model.plain import to_plain
from vrmltools.x3d.reader import read_x3d
from vrmltools.x3d.writer import X3dWriter, dump_x3d, serialize

FILES = vrml97_files()
X3D_FILES = [e for e in entries() if e.category == "x3d" and e.dialect == "x3d-xml"]


def codes(data: bytes) -> list[str]:
    try:
        return [d.code for d in read_x3d(data).diagnostics]
    except VrmlError as error:
        return [d.code for d in error.diagnostics]


def round_trip(scene):
    writer = X3dWriter(scene.filename)
    data = serialize(writer.document(scene))
    return writer, read_x3d(data, scene.filename)


def test_a_small_world_reads_into_the_scene_model():
    scene = read_x3d(
        b'<?xml version="1.0" encoding="UTF-8"?><X3D profile="Interchange" version="3.3">'
        b'<Scene><Transform DEF="T" translation="1 2 3"><Shape><Box size="1 1 1"/></Shape>'
        b'</Transform><LOD><Group USE="T" containerField="children"/></LOD>'
        b'<PositionInterpolator DEF="C" key="0 1" keyValue="1 1 1, 2 2 2"/>'
        b'<ROUTE fromNode="C" fromField="value_changed" toNode="T" toField="set_scale"/>'
        b"</Scene></X3D>"
    )
    transform, lod, clock, route = scene.statements
    assert transform.name == "T" and transform["translation"] == (1.0, 2.0, 3.0)
    assert transform["children"][0]["geometry"]["size"] == (1.0, 1.0, 1.0)
    assert lod.fields["level"] == [transform]  # X3D LOD.children is VRML97 LOD.level
    assert clock["keyValue"].tolist() == [[1, 1, 1], [2, 2, 2]]
    assert (route.source_node, route.target_node) == (clock, transform)


def test_no_external_entity_nor_dtd_is_loaded(tmp_path):
    """Internal entities are expanded (within libxml2's amplification limit); a file's or
    the network's never are."""
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP SECRET", encoding="utf-8")
    hostile = (
        f'<?xml version="1.0"?><!DOCTYPE X3D [<!ENTITY x SYSTEM "file://{secret}">'
        '<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>'
        '<X3D><Scene><WorldInfo title="&x;&b;"/></Scene></X3D>'
    ).encode()
    try:
        scene = read_x3d(hostile)
    except VrmlError:
        return  # refused: fine as well
    title = scene.statements[0].fields.get("title", "")
    assert "TOP SECRET" not in title and "aaaaaaaaaa" not in title


def test_values_beyond_the_limits_are_refused_clearly():
    huge = b'<X3D><Scene><Shape><IndexedFaceSet coordIndex="' + b"0 1 2 -1 " * 1_300_000
    assert codes(huge + b'"/></Shape></Scene></X3D>') == ["X112"]


@pytest.mark.parametrize("depth", [101, 199, 300])  # past our bound (the VRML reader's); libxml2's
def test_nesting_is_bounded(depth):
    deep = b"<X3D><Scene>" + b"<Group>" * depth + b"</Group>" * depth + b"</Scene></X3D>"
    assert codes(deep) == ["X112"]


def test_a_world_as_deep_as_the_bound_writes_out_and_reads_back():
    deep = b"<X3D><Scene>" + b"<Group>" * 100 + b"</Group>" * 100 + b"</Scene></X3D>"
    text = vrmltools.dump(read_x3d(deep))
    assert text.count("Group {") == 100 and not vrmltools.parse(text).diagnostics


@pytest.mark.parametrize(
    ("data", "code"),
    [
        (b"<X3D><Scene></X3D>", "X110"),
        (b"<html/>", "X111"),
        (b"<X3D><Scene><Group USE='A'/></Scene></X3D>", "X116"),
        (b"<X3D><Scene><Box size='1 1'/></Scene></X3D>", "X118"),
        (b"<X3D><Scene><Foo/></Scene></X3D>", "X114"),
        (b"<X3D><Scene><MetadataString/></Scene></X3D>", "X115"),
    ],
)
def test_bad_x3d_gives_its_code(data, code):
    assert code in codes(data)


def test_load_sniffs_x3d_xml_plain_and_gzip(tmp_path):
    xml = b'<?xml version="1.0"?><X3D><Scene><Group DEF="G"/></Scene></X3D>'
    (tmp_path / "a.x3d").write_bytes(xml)
    (tmp_path / "b.x3dz").write_bytes(gzip.compress(xml))
    for name in ("a.x3d", "b.x3dz"):
        assert list(vrmltools.load(tmp_path / name).defs) == ["G"]


def test_defaults_x3d_changed_are_read_as_x3d_means_them():
    scene = read_x3d(
        b"<X3D><Scene><NavigationInfo/><SpotLight cutOffAngle='1'/>"
        b"<Shape><ElevationGrid/></Shape></Scene></X3D>"
    )
    navigation, light, shape = scene.statements
    assert navigation.fields["type"] == ["EXAMINE", "ANY"]
    assert (light.fields["beamWidth"], light.fields["cutOffAngle"]) == (0.7854, 1.0)
    grid = shape.fields["geometry"]
    assert (grid.fields["xDimension"], grid.fields["zDimension"]) == (2, 2)
    assert list(grid.fields["height"]) == [0, 0, 0, 0]


def test_fmt_writes_vrml97_from_x3d(tmp_path):
    source = tmp_path / "w.x3d"
    source.write_bytes(
        b"<X3D><Scene><Switch whichChoice='0'><Shape><Box/></Shape></Switch></Scene></X3D>"
    )
    assert vrmltools.cli.main(["fmt", str(source), "-o", str(tmp_path / "w.wrl")]) == 0
    text = (tmp_path / "w.wrl").read_text(encoding="utf-8")
    assert "choice [" in text and "Box" in text


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_vrml97_to_x3d_and_back_is_a_semantic_round_trip(entry):
    scene = vrmltools.load(entry.path)
    writer, again = round_trip(scene)
    assert to_plain(comparable(again)) == to_plain(comparable(as_written(scene, writer)))


@pytest.mark.parametrize("entry", FILES + X3D_FILES, ids=ids(FILES + X3D_FILES))
def test_x3d_output_is_a_fixed_point(entry):
    """write(read(write(scene))) == write(scene): the X3D the writer gives reads back to a
    scene it writes byte for byte the same (X3D corpus files after one pass too)."""
    first, _ = dump_x3d(vrmltools.load(entry.path))
    second, _ = dump_x3d(read_x3d(first, str(entry.path)))
    assert second == first


@pytest.mark.parametrize(
    "text", ["1", "1 2.5 3", "hello", "hello world", "}", "a # b", '"a" "b"', "Transform {"]
)
def test_a_value_of_a_field_no_proto_declares_reads_back_as_written(text):
    """Kept as written (X117): it must not gain quotes at every pass, and the VRML97 it
    is written as must read (a bare 'a # b' would make a comment of the rest)."""
    xml = (
        '<X3D><Scene><ProtoDeclare name="M"><ProtoBody><Group/></ProtoBody></ProtoDeclare>'
        f'<ProtoInstance name="M"><fieldValue name="whatever" value={quoteattr(text)}/>'
        "</ProtoInstance></Scene></X3D>"
    ).encode()
    first, _ = dump_x3d(read_x3d(xml))
    second, _ = dump_x3d(read_x3d(first))
    assert second == first
    again = vrmltools.parse(vrmltools.dump(read_x3d(xml)))
    assert [d.code for d in again.diagnostics] == ["V302"]  # the undeclared field, only


@pytest.mark.parametrize("entry", X3D_FILES, ids=ids(X3D_FILES))
def test_corpus_x3d_files_read_and_write_as_vrml97(entry):
    scene = vrmltools.load(entry.path)
    assert scene.nodes
    again = vrmltools.parse(vrmltools.dump(scene))  # fmt's output reads back without errors
    assert [n.type for n in again.walk()] == [n.type for n in scene.walk()]


SAMPLE = (
    b'<?xml version="1.0"?><X3D profile="Interchange" version="3.3"><head><meta name="a" '
    b'content="b"/></head><Scene><Transform DEF="T" translation="1 2 3"><Shape><Box/></Shape>'
    b'</Transform><ROUTE fromNode="T" fromField="translation" toNode="T" toField="set_scale"/>'
    b"</Scene></X3D>"
)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, len(SAMPLE) - 1), st.integers(1, 8), st.binary(max_size=8))
def test_damaged_x3d_gives_located_errors_not_tracebacks(at, cut, junk):
    damaged = SAMPLE[:at] + junk + SAMPLE[at + cut :]
    try:
        read_x3d(damaged, "damaged.x3d")
    except VrmlError as error:
        assert all(
            d.location is not None and d.location.file == "damaged.x3d" for d in error.diagnostics
        )


TAGS = [
    "Group",
    "Transform",
    "Shape",
    "Box",
    "Script",
    "ProtoDeclare",
    "ProtoInterface",
    "ProtoBody",
    "ProtoInstance",
    "fieldValue",
    "field",
    "IS",
    "connect",
    "ROUTE",
    "LOD",
    "MetadataSet",
    "ExternProtoDeclare",
    "Zork",
]
ATTRS = [
    "DEF",
    "USE",
    "containerField",
    "children",
    "translation",
    "name",
    "value",
    "type",
    "accessType",
    "fromNode",
    "toNode",
    "fromField",
    "toField",
    "nodeField",
    "protoField",
    "url",
    "size",
    "level",
]
VALUES = [
    "A",
    "B",
    "children",
    "1 2 3",
    "SFNode",
    "MFNode",
    "SFFloat",
    "inputOutput",
    "initializeOnly",
    '"x"',
    "",
    "true",
    "geometry",
    "P",
]


@st.composite
def elements(draw, depth=0):
    tag = draw(st.sampled_from(TAGS))
    attrs = draw(st.dictionaries(st.sampled_from(ATTRS), st.sampled_from(VALUES), max_size=4))
    children = [] if depth > 3 else draw(st.lists(elements(depth=depth + 1), max_size=3))
    text = "".join(f' {k}="{v.replace(chr(34), "&quot;")}"' for k, v in attrs.items())
    return f"<{tag}{text}>{''.join(children)}</{tag}>"


@settings(max_examples=300, deadline=None)
@given(st.lists(elements(), max_size=4))
def test_any_x3d_structure_reads_or_gives_located_errors(body):
    data = ("<X3D><Scene>" + "".join(body) + "</Scene></X3D>").encode()
    try:
        scene = read_x3d(data, "fuzz.x3d")
    except VrmlError as error:
        assert all(d.location is not None for d in error.diagnostics)
        return
    vrmltools.dump(scene)  # what was read can be written as VRML97, and as X3D again
    etree.fromstring(dump_x3d(scene)[0])


def test_a_use_inside_the_node_it_names_is_a_cycle():
    looped = b'<X3D><Scene><Group DEF="A"><Group USE="A"/></Group></Scene></X3D>'
    assert codes(looped) == ["V401"]


@pytest.mark.parametrize(
    ("body", "code"),
    [
        (b'<Group DEF="A"/><Group USE="A"><Shape/></Group>', "X119"),  # its children are lost
        (b'<Group DEF="A"/><Group USE="A" DEF="B"/>', "X119"),  # so is its DEF
        (b'<Group DEF="A"/><Group DEF="A"/>', "V406"),
        (b'<WorldInfo info=\'"a" "b\'/>', "X118"),  # an unclosed quote would drop "b"
    ],
)
def test_what_would_be_lost_is_said(body, code):
    assert code in codes(b"<X3D><Scene>" + body + b"</Scene></X3D>")


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be"])
def test_a_utf16_document_with_its_byte_order_mark_reads_as_x3d(tmp_path, encoding):
    text = '<?xml version="1.0" encoding="UTF-16"?>\n<X3D><Scene><WorldInfo title="café"/></Scene></X3D>\n'
    path = tmp_path / "u16.x3d"
    path.write_bytes((b"\xfe\xff" if encoding == "utf-16-be" else b"") + text.encode(encoding))
    assert vrmltools.load(path).nodes[0]["title"] == "café"


def scene_of(body: bytes, *, head: bytes = b"") -> vrmltools.Scene:
    return read_x3d(b"<X3D>" + head + b"<Scene>" + body + b"</Scene></X3D>")


@pytest.mark.parametrize(
    ("body", "code"),
    [  # what the VRML97 reader says of the same world, said of its X3D
        (
            b'<TimeSensor DEF="T"/><Transform DEF="X"/>'
            b'<ROUTE fromNode="T" fromField="fraction_changd" toNode="X" toField="set_scale"/>',
            "V403",
        ),
        (
            b'<TimeSensor DEF="T"/><Transform DEF="X"/>'
            b'<ROUTE fromNode="T" fromField="isActive" toNode="X" toField="set_scale"/>',
            "V405",
        ),
        (
            b'<PositionInterpolator DEF="P"/><Transform DEF="X"/>'
            b'<ROUTE fromNode="X" fromField="translation_changed" toNode="P" toField="value_changed"/>',
            "V404",
        ),
        (
            b'<ProtoDeclare name="P"><ProtoInterface><field name="s" type="SFFloat" '
            b'accessType="inputOutput" value="1"/></ProtoInterface><ProtoBody><Transform><IS>'
            b'<connect nodeField="translation" protoField="s"/></IS></Transform></ProtoBody>'
            b"</ProtoDeclare>",
            "V502",
        ),
        (
            b'<ProtoDeclare name="P"><ProtoBody><Transform><IS><connect nodeField="translation" '
            b'protoField="none"/></IS></Transform></ProtoBody></ProtoDeclare>',
            "V501",
        ),
        (b'<Transform translaton="1 2 3"/>', "V302"),
        (b'<Transform><Material containerField="children"/></Transform>', "V305"),
        (b"<Shape><Box/><Sphere/></Shape>", "V306"),
        (
            b'<Shape><IndexedFaceSet coordIndex="0 1 7 -1"><Coordinate point="0 0 0, 1 0 0, 0 1 0"/>'
            b"</IndexedFaceSet></Shape>",
            "V604",
        ),
        (b'<Switch whichChoice="3000000000"/>', "V303"),
        (b'<IndexedLineSet coordIndex="0 3000000000"/>', "V312"),
        (b'<Transform rotation="0 1 0 nan"/>', "X118"),
        (b'<Transform translation="inf 0 0"/>', "X118"),
        (b'<Transform translation="1_000 0 0"/>', "X118"),
        (b"<WorldInfo info='\"C:\\new\"'/>", "V205"),
        (b'<Viewpoint centerOfRotation="0 1 0"/>', "X121"),
        (b'<Group DEF="a"/><Group DEF="a.3"/><Group USE="a"/>', None),  # kept apart: a, a_3
        (
            b'<ProtoDeclare name="P"><ProtoBody><Group/></ProtoBody></ProtoDeclare>'
            b'<ProtoInstance name="P"><MetadataString/></ProtoInstance>',
            "X117",
        ),
    ],
)
def test_x3d_input_is_checked_as_vrml97_input_is(body, code):
    found = codes(b"<X3D><Scene>" + body + b"</Scene></X3D>")
    assert (code in found) if code else not found, found


def test_mfbool_values_are_kept():
    scene = scene_of(
        b'<BooleanSequencer key="0 1" keyValue="true false"/>'
        b'<Script><field name="f" type="MFBool" accessType="initializeOnly" value="true true"/>'
        b"</Script>"
    )
    again, _ = dump_x3d(scene)
    assert b'keyValue="true false"' in again and b'value="true true"' in again
    text = vrmltools.writers.vrml97.dump(scene)
    assert "keyValue [ TRUE FALSE ]" in text and "field MFBool f [ TRUE TRUE ]" in text


def test_a_protos_names_stay_in_its_body():
    body = (
        b'<ProtoDeclare name="P"><ProtoBody><TouchSensor DEF="TS"/></ProtoBody></ProtoDeclare>'
        b'<ProtoInstance name="P"/><Group DEF="G"/>'
        b'<ROUTE fromNode="TS" fromField="isActive" toNode="G" toField="set_bboxCenter"/>'
    )
    assert "X116" in codes(b"<X3D><Scene>" + body + b"</Scene></X3D>")


def test_names_that_vrml97_cannot_hold_stay_as_written_and_clashes_are_renamed():
    scene = scene_of(
        b'<Group DEF="a_x0020_b"/><Group DEF="ok_x003A_1"/><Group DEF="Box.001"/>'
        b'<Group DEF="Box_001"/><Group DEF="M"/><Group DEF="M.2"/><Group USE="M"/>'
    )
    assert list(scene.defs) == ["a_x0020_b", "ok:1", "Box_001", "Box_001_2", "M", "M_2"]
    assert [d.code for d in scene.diagnostics] == ["X120"]


def test_a_nested_scripts_fields_are_not_the_protos():
    scene = scene_of(
        b'<ProtoDeclare name="P"><ProtoInterface><field name="n" type="SFNode" '
        b'accessType="initializeOnly"><Script><field name="hidden" type="SFInt32" '
        b'accessType="initializeOnly" value="7"/></Script></field></ProtoInterface>'
        b"<ProtoBody><Group/></ProtoBody></ProtoDeclare>"
    )
    (proto,) = scene.statements
    assert [d.name for d in proto.interface] == ["n"]


def test_script_code_and_urls_are_all_kept_and_entities_expanded():
    scene = read_x3d(
        b'<?xml version="1.0"?><!DOCTYPE X3D [<!ENTITY body "function f() {}">]>'
        b'<X3D><Scene><Script url=\'"s.js"\'>\n  <field name="a" type="SFInt32" '
        b'accessType="initializeOnly" value="1"/>\n  <![CDATA[ecmascript: &body;]]>'
        b"\n</Script><Script>ecmascript: &body;</Script></Scene></X3D>"
    )
    first, second = scene.statements
    assert first["url"] == ["s.js", "ecmascript: &body;"]  # CDATA holds no entity
    assert second["url"] == ["ecmascript: function f() {}"]


def test_xml_that_is_not_x3d_is_refused_as_such(tmp_path):
    for name, data, code in [
        ("c.x3d", b"<!-- a comment first --><X3D><Scene><Group DEF='G'/></Scene></X3D>", None),
        (
            "n.x3d",
            b'<X3D xmlns="http://www.web3d.org/specifications/x3d-namespace">'
            b"<Scene><Group DEF='G'/></Scene></X3D>",
            None,
        ),
        ("h.wrl", b"<html><body/></html>", "X111"),
        ("e.x3d", b"", "X110"),
    ]:
        path = tmp_path / name
        path.write_bytes(data)
        try:
            names = list(vrmltools.load(path).defs)
        except VrmlError as error:
            assert error.first.code == code, (name, str(error))
        else:
            assert code is None and names == ["G"], name


def test_units_are_said_to_be_dropped():
    scene = scene_of(
        b"<Group/>", head=b"<head><unit category='length' conversionFactor='0.01'/></head>"
    )
    assert [d.code for d in scene.diagnostics] == ["X113"]


def test_a_geometry_proto_instance_goes_in_the_shapes_geometry():
    scene = scene_of(
        b'<ProtoDeclare name="Geo"><ProtoBody><Box/></ProtoBody></ProtoDeclare>'
        b'<Shape><ProtoInstance name="Geo"/></Shape>'
    )
    shape = scene.statements[1]
    assert shape["geometry"].type == "Geo" and not scene.diagnostics
