"""Faults the X3D XML reader must report (a sweep's findings): each gives a located
diagnostic, and what ``fmt`` writes from a document it accepts reads back."""

from __future__ import annotations

import pytest

import vrmltools
import vrmltools.cli
from vrmltools.errors import VrmlError
from vrmltools.model.scene import Node, ProtoDeclaration
from vrmltools.x3d.reader import read_x3d
from vrmltools.x3d.writer import X3dWriter, serialize


def W(body: str) -> bytes:
    return f'<X3D version="3.3"><Scene>{body}</Scene></X3D>'.encode()


def diagnostics(data: bytes) -> list:
    try:
        return list(read_x3d(data, "t.x3d").diagnostics)
    except VrmlError as error:
        return list(error.diagnostics)


def codes(data: bytes) -> list[str]:
    return [d.code for d in diagnostics(data)]


def fmt_reads_back(tmp_path, data: bytes) -> str:
    """``fmt`` the document; what it writes must read back without errors."""
    source, out = tmp_path / "in.x3d", tmp_path / "out.wrl"
    source.write_bytes(data)
    assert vrmltools.cli.main(["fmt", str(source), "-o", str(out), "--force"]) == 0
    text = out.read_text(encoding="utf-8")
    again = vrmltools.load(out)
    assert not [d for d in again.diagnostics if d.is_error]
    return text


PROTO_T = (
    '<ProtoDeclare name="P"><ProtoInterface><field name="t" type="SFVec3f"'
    ' accessType="inputOutput"{value}/></ProtoInterface><ProtoBody><Group/></ProtoBody>'
    "</ProtoDeclare>"
)


# 1. a field without value takes its type's default; a fieldValue without one is ignored


def test_a_field_without_value_takes_its_types_default(tmp_path):
    data = W(PROTO_T.format(value=""))
    (proto,) = read_x3d(data).statements
    assert isinstance(proto, ProtoDeclaration) and proto.interface[0].value == (0.0, 0.0, 0.0)
    assert "exposedField SFVec3f t 0 0 0" in fmt_reads_back(tmp_path, data)
    writer = X3dWriter(None)
    serialize(writer.document(read_x3d(data)))  # no traceback


@pytest.mark.parametrize(
    ("type_name", "value"),
    [
        ("SFRotation", (0.0, 0.0, 1.0, 0.0)),
        ("SFTime", -1.0),
        ("SFBool", False),
        ("SFString", ""),
        ("SFNode", None),
        ("MFString", []),
    ],
)
def test_a_script_field_without_value_takes_its_types_default(tmp_path, type_name, value):
    data = W(f'<Script><field name="a" type="{type_name}" accessType="initializeOnly"/></Script>')
    (script,) = read_x3d(data).statements
    assert script.interface[0].value == value
    fmt_reads_back(tmp_path, data)


def test_a_fieldvalue_without_value_is_ignored_with_a_warning(tmp_path):
    data = W(
        PROTO_T.format(value=' value="1 2 3"')
        + '<ProtoInstance name="P"><fieldValue name="t"/></ProtoInstance>'
    )
    found = diagnostics(data)
    assert [d.code for d in found] == ["X123"] and found[0].location.line == 1
    instance = read_x3d(data).statements[1]
    assert "t" not in instance.fields
    fmt_reads_back(tmp_path, data)


# 2. a required attribute missing is a located error; an unknown type V309


@pytest.mark.parametrize(
    "body",
    [
        '<TimeSensor DEF="T"/><PositionInterpolator DEF="P"/>'
        '<ROUTE fromNode="T" fromField="fraction_changed" toNode="P"/>',
        '<ProtoDeclare name="P"><ProtoBody><Transform><IS><connect/></IS></Transform>'
        "</ProtoBody></ProtoDeclare>",
        '<ProtoDeclare name="P"><ProtoBody><Group/></ProtoBody></ProtoDeclare>'
        '<ProtoInstance name="P"><fieldValue value="1"/></ProtoInstance>',
        '<Script><field accessType="initializeOnly" value="1"/></Script>',
        '<Script><field name="t" accessType="initializeOnly" value="1"/></Script>',
    ],
)
def test_a_missing_required_attribute_is_an_error(body):
    found = [d for d in diagnostics(W(body)) if d.code == "X122"]
    assert found and found[0].is_error and found[0].location.file == "t.x3d"
    with pytest.raises(VrmlError):
        read_x3d(W(body))


@pytest.mark.parametrize(
    "body",
    [
        '<Script><field name="t" type="SFFoo" accessType="initializeOnly" value="1"/></Script>',
        '<ProtoDeclare name="P"><ProtoInterface><field name="t" type="SFFoo"'
        ' accessType="initializeOnly" value="1"/></ProtoInterface><ProtoBody><Group/>'
        "</ProtoBody></ProtoDeclare>",
    ],
)
def test_an_unknown_field_type_is_v309(body):
    assert "V309" in codes(W(body))


# 3. names VRML97 cannot hold are errors; foreign elements are skipped


@pytest.mark.parametrize("name", ["a b", "1abc", "", "a{b}", "a#b", "a,b"])
def test_a_def_that_is_no_vrml97_name_is_an_error(name):
    assert "X124" in codes(W(f'<Group DEF="{name}"/><Group USE="{name}"/>'))


@pytest.mark.parametrize(
    "body",
    [
        '<ProtoDeclare name="{n}"><ProtoBody><Group/></ProtoBody></ProtoDeclare>',
        '<Script><field name="{n}" type="SFFloat" accessType="initializeOnly" value="1"/></Script>',
    ],
)
@pytest.mark.parametrize("name", ["", "a b", "1P"])
def test_proto_and_field_names_vrml97_cannot_hold_are_errors(body, name):
    assert "X124" in codes(W(body.format(n=name)))


@pytest.mark.parametrize("name", ["a b", "1P", "a.b"])
def test_a_container_field_vrml97_cannot_hold_is_an_error(name):
    assert "X124" in codes(W(f'<Shape><Box containerField="{name}"/></Shape>'))


@pytest.mark.parametrize(
    "body",
    [
        '<foo:Bar xmlns:foo="urn:foo"/>',
        '<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="x.x3d"/>',
        '<field name="x" type="SFFloat" accessType="initializeOnly" value="1"/>',
        '<Group><field name="x" type="SFFloat" accessType="initializeOnly"/></Group>',
    ],
)
def test_an_element_where_no_node_may_stand_is_skipped(tmp_path, body):
    found = diagnostics(W(body))
    assert [d.code for d in found] == ["X125"] and found[0].location.line == 1
    text = fmt_reads_back(tmp_path, W(body))
    assert "{" not in text.split("\n", 1)[1].replace("Group { }", "")


def test_a_foreign_element_in_an_x3d_namespaced_document_is_skipped():
    data = (
        b'<X3D xmlns="http://www.web3d.org/specifications/x3d-namespace" version="3.3">'
        b'<Scene><Group DEF="G"/><foo:Bar xmlns:foo="urn:foo"/></Scene></X3D>'
    )
    scene = read_x3d(data)
    assert [s.type for s in scene.statements] == ["Group"]
    assert codes(data) == ["X125"]


# 4. an empty ProtoBody


@pytest.mark.parametrize(
    "body",
    [
        "<ProtoBody/>",
        '<ProtoBody><ProtoDeclare name="Q"><ProtoBody><Group/></ProtoBody></ProtoDeclare>'
        "</ProtoBody>",
        "",
    ],
)
def test_a_proto_body_without_a_node_is_v504(body):
    assert "V504" in codes(W(f'<ProtoDeclare name="P">{body}</ProtoDeclare>'))


# 5. Script field clashes


@pytest.mark.parametrize(
    "fields",
    [
        '<field name="url" type="MFString" accessType="initializeOnly"/>',
        '<field name="x" type="SFFloat" accessType="initializeOnly" value="1"/>'
        '<field name="x" type="SFFloat" accessType="initializeOnly" value="2"/>',
        '<field name="x" type="SFFloat" accessType="initializeOnly" value="1"/>'
        '<field name="x" type="SFInt32" accessType="initializeOnly" value="2"/>',
    ],
)
def test_script_field_clashes_are_v505(fields):
    assert "V505" in codes(W(f"<Script>{fields}</Script>"))


def test_a_script_field_declared_again_for_a_second_is_is_fine():
    data = W(
        '<ProtoDeclare name="P"><ProtoInterface>'
        '<field name="a" type="SFFloat" accessType="inputOnly"/>'
        '<field name="b" type="SFFloat" accessType="inputOnly"/></ProtoInterface>'
        '<ProtoBody><Script><field name="x" type="SFFloat" accessType="inputOnly"/>'
        '<field name="x" type="SFFloat" accessType="inputOnly"/><IS>'
        '<connect nodeField="x" protoField="a"/><connect nodeField="x" protoField="b"/>'
        "</IS></Script></ProtoBody></ProtoDeclare>"
    )
    assert "V505" not in codes(data)


def test_a_proto_field_declared_twice_is_v505():
    field = '<field name="t" type="SFFloat" accessType="initializeOnly" value="1"/>'
    data = W(
        f'<ProtoDeclare name="P"><ProtoInterface>{field}{field}</ProtoInterface>'
        "<ProtoBody><Group/></ProtoBody></ProtoDeclare>"
    )
    assert "V505" in codes(data)


# 6. SFImage values as the VRML97 reader checks them


@pytest.mark.parametrize(
    "image", ["1 1 1 4294967296", "1 1 3 -1", "1 1 9 0", "-1 -1 1 5", "1 1 1 256"]
)
def test_bad_sfimage_values_are_located_errors(image):
    found = diagnostics(
        W(f'<Shape><Appearance><PixelTexture image="{image}"/></Appearance></Shape>')
    )
    assert [d.code for d in found] == ["X118"] and found[0].location.line == 1


def test_good_sfimage_values_still_read():
    scene = read_x3d(
        W('<Shape><Appearance><PixelTexture image="2 1 1 0xFF 0"/></Appearance></Shape>')
    )
    image = scene.statements[0]["appearance"]["texture"]["image"]
    assert (image.width, image.height, image.components) == (2, 1, 1)
    assert image.pixels.tolist() == [255, 0]


# 7. a second Scene


def test_a_second_scene_is_reported_with_what_it_held():
    data = (
        b'<X3D version="3.3"><Scene><Group DEF="A"/></Scene><Scene><Group DEF="B"/></Scene></X3D>'
    )
    found = diagnostics(data)
    assert [d.code for d in found] == ["X125"]
    assert "Scene" in found[0].message and "'B'" in found[0].message
    assert [s.name for s in read_x3d(data).statements] == ["A"]


# 8. an unrelated PROTO named Joint


HUMANOID = (
    '<HAnimHumanoid name="h"><HAnimJoint name="HumanoidRoot" containerField="skeleton">'
    '<HAnimSegment DEF="s" name="sacrum"/></HAnimJoint></HAnimHumanoid>'
)
USER_JOINT = (
    '<ProtoDeclare name="Joint"><ProtoInterface><field name="foo" type="SFFloat"'
    ' accessType="initializeOnly" value="1"/></ProtoInterface><ProtoBody><Group/></ProtoBody>'
    "</ProtoDeclare>"
)


@pytest.mark.parametrize("body", [USER_JOINT + HUMANOID, HUMANOID + USER_JOINT])
def test_an_hanim_joint_is_not_an_unrelated_proto_named_joint(tmp_path, body):
    from vrmltools.hanim import check_humanoids
    from vrmltools.hanim.discovery import role_of

    scene = read_x3d(W(body))
    humanoid = next(s for s in scene.statements if isinstance(s, Node))
    (joint,) = humanoid.fields["humanoidBody"]
    assert role_of(joint.spec) == "Joint" and "center" in joint.spec.fields
    assert joint.fields["name"] == "HumanoidRoot"
    fmt_reads_back(tmp_path, W(body))
    again = vrmltools.load(tmp_path / "out.wrl")
    assert len(check_humanoids(again).humanoids) == 1


# 9. HAnimDisplacer without a Displacer PROTO


def test_an_hanim_displacer_without_a_displacer_proto_stays_an_x3d_node(tmp_path):
    data = W(
        '<HAnimHumanoid name="h"><HAnimJoint name="HumanoidRoot" containerField="skeleton">'
        '<HAnimSegment name="sacrum"><HAnimDisplacer name="d" coordIndex="0"'
        ' displacements="0 0 1" containerField="displacers"/></HAnimSegment></HAnimJoint>'
        "</HAnimHumanoid>"
    )
    assert "X114" not in codes(data) and "X115" in codes(data)
    scene = read_x3d(data)
    assert not any(
        isinstance(s, ProtoDeclaration) and s.name == "Displacer" for s in scene.statements
    )
    text = fmt_reads_back(tmp_path, data)
    assert "HAnimDisplacer {" in text and "Displacer {" not in text.replace("HAnimDisplacer {", "")


ONE_LINE = (
    '<?xml version="1.0"?>\n<X3D version="3.3"><Scene><!-- <Box/> --><Transform DEF="T"/>'
    '<Sphere radius="-1"/><Box size="-1 2 3"/><![CDATA[<Cone/>]]></Scene></X3D>\n'
)


def test_findings_in_one_line_of_x3d_point_at_their_elements():
    # libxml2 gives lines only: a minified document's findings were all at column 1
    scene = read_x3d(ONE_LINE.encode(), "w.x3d")
    line = ONE_LINE.splitlines()[1]
    found = {d.message.split(":")[0]: d for d in scene.diagnostics if d.code == "V606"}
    for text, tag in (("Sphere.radius", "<Sphere"), ("Box.size", "<Box size")):
        at = found[text].location
        assert (at.line, at.column) == (2, line.index(tag) + 1)
        assert found[text].source_line == line


def test_an_entity_holding_markup_leaves_lines_alone():
    # its elements have no start tag in the bytes: columns cannot be counted, lines still are
    text = (
        '<?xml version="1.0"?>\n<!DOCTYPE X3D [ <!ENTITY s "<Sphere radius=\'-1\'/>"> ]>\n'
        '<X3D version="3.3"><Scene>&s;<Box size="-1 2 3"/></Scene></X3D>\n'
    )
    scene = read_x3d(text.encode(), "w.x3d")
    found = {d.message.split(":")[0]: d.location for d in scene.diagnostics if d.code == "V606"}
    assert {at.column for at in found.values()} == {1} and found["Box.size"].line == 3


def test_a_start_tag_over_several_lines_is_placed_where_it_starts():
    # libxml2's line is where the tag ends
    text = '<X3D version="3.3"><Scene>\n  <Sphere\n     radius="-1"/>\n</Scene></X3D>\n'
    (found,) = [d for d in read_x3d(text.encode(), "w.x3d").diagnostics if d.code == "V606"]
    assert (found.location.line, found.location.column) == (2, 3)
    assert found.source_line == "  <Sphere"


def test_a_utf8_document_with_windows_1252_bytes_is_read_with_a_warning():
    # as a VRML97 file is: legacy exporters declared UTF-8 and wrote their code page
    text = b'<?xml version="1.0" encoding="UTF-8"?>\n<X3D><Scene><WorldInfo title="caf\xe9"/>'
    scene = read_x3d(text + b"</Scene></X3D>\n", "w.x3d")
    (warning,) = scene.diagnostics
    assert warning.code == "V104" and (warning.location.line, warning.location.column) == (2, 34)
    assert scene.statements[0]["title"] == "café"
    # a declared ISO-8859-1 is libxml2's to read, and UTF-16 is never taken for UTF-8
    latin = text.replace(b"UTF-8", b"ISO-8859-1") + b"</Scene></X3D>\n"
    assert read_x3d(latin, "w.x3d").diagnostics == []
    wide = (text.decode("latin-1") + "</Scene></X3D>\n").replace("UTF-8", "UTF-16")
    assert read_x3d(wide.encode("utf-16"), "w.x3d").statements[0]["title"] == "café"


@pytest.mark.parametrize(
    ("data", "code", "line"),
    [
        (
            b'<X3D>\n<Scene>\n<Transform translation="0 1 0>\n</Scene></X3D>\n',
            "X110",
            "</Scene></X3D>",
        ),
        (b'<?xml version="1.0"?>\n<html><body/></html>\n', "X111", "<html><body/></html>"),
    ],
    ids=["not-well-formed", "not-x3d"],
)
def test_an_unreadable_document_is_reported_with_its_source_line(data, code, line):
    (found,) = [d for d in diagnostics(data) if d.is_error]
    assert found.code == code and found.source_line == line
    assert found.location.line == data.decode().split("\n").index(line) + 1
    assert ", line " not in found.message  # libxml2's own position: the location says it
