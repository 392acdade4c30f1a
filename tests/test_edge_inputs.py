"""Inputs at the edges of what the readers take: other encodings, white space before the XML
declaration, stray text in X3D elements, names an inputOutput implies, lone CRs, fields with
no value to write, unreadable files beside a world, BVH offsets past reach.  Each gives one
located diagnostic with its code (an error and a non-zero exit, or a warning and a read)."""

from __future__ import annotations

from pathlib import Path

import pytest

import vrmltools
from vrmltools.cli import main
from vrmltools.errors import Diagnostic, Location, VrmlError
from vrmltools.externals import why_unreadable
from vrmltools.io import wide_encoding
from vrmltools.model.scene import FieldDecl, ProtoDeclaration, Scene
from vrmltools.writers.vrml97 import dump
from vrmltools.x3d.reader import read_x3d

WORLD = '#VRML V2.0 utf8\nWorldInfo { title "café" }\n'
X3D_BODY = '<X3D><Scene><WorldInfo title="café"/></Scene></X3D>\n'
X3D_DECLARED = '<?xml version="1.0" encoding="{}"?>\n' + X3D_BODY


def check(path: Path, capsys: pytest.CaptureFixture[str], *options: str) -> tuple[int, str]:
    """``check``'s exit status and report (on standard output)."""
    status = main(["check", *options, str(path)])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return status, out


def codes_of(data: bytes) -> list[str]:
    try:
        return [d.code for d in read_x3d(data, "t.x3d").diagnostics]
    except VrmlError as error:
        return [d.code for d in error.diagnostics]


# 1. encodings a reader does not take: one error that names the encoding -----------------


@pytest.mark.parametrize(
    ("codec", "named"),
    [
        ("utf-16", "UTF-16LE"),  # with its byte order mark
        ("utf-16-be", "UTF-16BE"),
        ("utf-16-le", "UTF-16LE"),
        ("utf-32", "UTF-32LE"),
        ("utf-32-be", "UTF-32BE"),
        ("cp037", "EBCDIC"),
    ],
)
def test_vrml97_in_another_encoding_is_one_error_naming_it(tmp_path, capsys, codec, named):
    path = tmp_path / "w.wrl"
    path.write_bytes(WORLD.encode(codec))
    status, err = check(path, capsys)
    assert status == 1
    assert f"w.wrl:1:1: error: the file is {named} text; VRML97 files are UTF-8 [V115]" in err
    assert err.count("error:") == 1  # no V200 or V201 about NUL bytes after it


@pytest.mark.parametrize("declared", [True, False])
def test_x3d_in_ebcdic_is_one_error_naming_it(tmp_path, capsys, declared):
    path = tmp_path / "w.x3d"
    text = X3D_DECLARED.format("IBM037") if declared else X3D_BODY
    path.write_bytes(text.encode("cp037"))
    status, err = check(path, capsys)
    assert status == 1
    assert "w.x3d:1:1: error: the file is EBCDIC text; X3D XML is read in UTF-8" in err
    assert "[V115]" in err and err.count("error:") == 1


@pytest.mark.parametrize(("codec", "named"), [("utf-16-be", "UTF-16BE"), ("utf-16-le", "UTF-16LE")])
@pytest.mark.parametrize("declared", [True, False])
def test_utf16_x3d_without_a_byte_order_mark_is_read_with_a_warning(
    tmp_path, codec, named, declared
):
    path = tmp_path / "w.x3d"
    path.write_bytes((X3D_DECLARED.format("UTF-16") if declared else X3D_BODY).encode(codec))
    scene = vrmltools.load(path)
    assert scene.nodes[0]["title"] == "café"
    (warning,) = scene.diagnostics
    assert warning.code == "X126" and str(warning.location) == f"{path}:1:1"
    assert f"{named} without the byte order mark" in warning.message


@pytest.mark.parametrize("codec", ["utf-32", "utf-32-be", "utf-32-le"])
def test_utf32_x3d_is_taken_for_xml_and_read(tmp_path, codec):
    """libxml2 reads UTF-32 by its mark or its NUL bytes: it must not reach the VRML97 reader."""
    path = tmp_path / "w.x3d"
    path.write_bytes(X3D_DECLARED.format("UTF-32").encode(codec))
    scene = vrmltools.load(path)
    assert scene.nodes[0]["title"] == "café" and not scene.diagnostics


@pytest.mark.parametrize(("codec", "named"), [("utf-16-be", "UTF-16BE"), ("utf-16-le", "UTF-16LE")])
def test_utf16_without_a_mark_is_told_by_its_first_characters_ascii_or_not(codec, named):
    found = wide_encoding("<é>ça</é>".encode(codec))
    assert found is not None and found.name == named


def test_binary_bytes_with_nuls_are_not_said_to_be_utf16(tmp_path, capsys):
    path = tmp_path / "w.wrl"
    path.write_bytes(b"\x00\x01\x00\x02\x00\xff" * 20)
    status, err = check(path, capsys)
    assert status == 1 and "[V115]" not in err


# 2. white space before the XML declaration: a warning, and the lines stay the file's ------


def test_white_space_before_the_xml_declaration_is_a_warning(tmp_path, capsys):
    path = tmp_path / "w.x3d"
    path.write_text(
        '\n\n  <?xml version="1.0" encoding="UTF-8"?>\n<X3D>\n<Scene>\n'
        '  <Transform><Box size="1 1"/></Transform>\n</Scene></X3D>\n'
    )
    status, err = check(path, capsys)
    assert status == 1  # the Box's error, not the declaration's
    assert f"{path}:3:3: warning: white space before the XML declaration" in err
    assert "[X127]" in err and "[X110]" not in err
    assert f"{path}:6:14: error: size: expected 3 numbers" in err  # still on its line


def test_a_declared_encoding_after_white_space_is_still_honoured():
    data = b'\n<?xml version="1.0" encoding="ISO-8859-1"?>\n' + X3D_BODY.encode("latin-1")
    scene = read_x3d(data, "t.x3d")
    assert scene.nodes[0]["title"] == "café"
    assert [d.code for d in scene.diagnostics] == ["X127"]


# 3. stray text in an element: a warning at the element, once each, bounded -----------------


def test_stray_text_in_an_element_is_a_warning_at_the_element():
    data = b"<X3D><Scene>\n  <Transform>hello<Shape/> world </Transform></Scene></X3D>"
    scene = read_x3d(data, "t.x3d")
    (warning,) = scene.diagnostics
    assert warning.code == "X128" and str(warning.location) == "t.x3d:2:3"
    assert "<Transform> holds text 'hello world'" in warning.message
    assert scene.nodes[0]["children"][0].type == "Shape"  # read on


def test_a_scripts_code_is_not_stray_text():
    data = b"<X3D><Scene><Script><![CDATA[ecmascript: function f() {}]]></Script></Scene></X3D>"
    assert codes_of(data) == []


def test_stray_text_is_said_a_bounded_number_of_times():
    body = "".join(f"<Group>t{i}</Group>" for i in range(25))
    found = read_x3d(f"<X3D><Scene>{body}</Scene></X3D>".encode(), "t.x3d").diagnostics
    assert [d.code for d in found] == ["X128"] * 21
    assert found[-1].message == "5 more elements hold text; ignored"


# 4. a name an inputOutput implies, declared again: V505, as in VRML97 ---------------------

CLASHES = [
    (
        '<ProtoDeclare name="P"><ProtoInterface>'
        '<field name="x" type="SFInt32" accessType="inputOutput"/>\n'
        '<field name="set_x" type="SFInt32" accessType="inputOnly"/>'
        "</ProtoInterface><ProtoBody><Group/></ProtoBody></ProtoDeclare>",
        "PROTO P declares set_x, which inputOutput x implies",
    ),
    (
        '<ExternProtoDeclare name="P" url=\'"p.wrl"\'>'
        '\n<field name="x_changed" type="SFInt32" accessType="outputOnly"/>'
        '<field name="x" type="SFInt32" accessType="inputOutput"/></ExternProtoDeclare>',
        "EXTERNPROTO P declares x_changed, which inputOutput x implies",
    ),
    (
        '<Script><field name="x" type="SFInt32" accessType="inputOutput"/>\n'
        '<field name="x_changed" type="SFInt32" accessType="outputOnly"/></Script>',
        "Script declares x_changed, which inputOutput x implies",
    ),
]


@pytest.mark.parametrize(("body", "message"), CLASHES)
def test_a_name_an_input_output_implies_is_v505_at_its_declaration(body, message):
    with pytest.raises(VrmlError) as error:
        read_x3d(f"<X3D><Scene>{body}</Scene></X3D>".encode(), "t.x3d")
    (clash,) = [d for d in error.value.diagnostics if d.code == "V505"]
    assert clash.message == message and str(clash.location) == "t.x3d:2:1"


def test_other_event_names_beside_an_input_output_are_fine():
    body = (
        '<Script><field name="x" type="SFInt32" accessType="inputOutput"/>'
        '<field name="set_y" type="SFInt32" accessType="inputOnly"/></Script>'
    )
    assert "V505" not in codes_of(f"<X3D><Scene>{body}</Scene></X3D>".encode())


def test_the_vrml97_readers_script_has_the_same_rule():
    text = "#VRML V2.0 utf8\nScript {\n  exposedField SFInt32 x 1\n  eventIn SFInt32 set_x\n}\n"
    with pytest.raises(VrmlError) as error:
        vrmltools.parse(text, "t.wrl")
    (clash,) = [d for d in error.value.diagnostics if d.code == "V505"]
    assert clash.message == "Script declares set_x, which exposedField x implies"
    assert str(clash.location) == "t.wrl:4:3"


# 5. a field declaration with no value: fmt refuses it, never writes "SFFoo b NULL" --------


def test_fmt_refuses_an_x3d_field_of_unknown_type_without_a_value(tmp_path, capsys):
    source, out = tmp_path / "in.x3d", tmp_path / "out.wrl"
    source.write_text(
        '<X3D><Scene><ProtoDeclare name="P"><ProtoInterface>\n'
        '<field name="b" type="SFFoo" accessType="initializeOnly"/>'
        "</ProtoInterface><ProtoBody><Group/></ProtoBody></ProtoDeclare></Scene></X3D>"
    )
    assert main(["fmt", str(source), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{source}:2:1: error: PROTO P: field SFFoo b has no value to write" in err
    assert "[V317]" in err and "Traceback" not in err
    assert not out.exists()


def test_an_unknown_type_with_a_value_and_an_sfnode_without_one_are_still_written(tmp_path):
    source = tmp_path / "in.x3d"
    source.write_text(
        '<X3D><Scene><ProtoDeclare name="P"><ProtoInterface>'
        '<field name="c" type="SFFoo" accessType="initializeOnly" value="1 2"/>'
        '<field name="n" type="SFNode" accessType="initializeOnly"/>'
        "</ProtoInterface><ProtoBody><Group/></ProtoBody></ProtoDeclare></Scene></X3D>"
    )
    text = dump(vrmltools.load(source))
    assert "field SFFoo c [ 1 2 ]" in text and "field SFNode n NULL" in text


def test_a_declaration_built_without_a_value_is_refused_not_written_half():
    decl = FieldDecl("field", "SFInt32", "count", location=Location("made.wrl", 3, 5))
    scene = Scene([ProtoDeclaration("P", [decl], [])])
    with pytest.raises(VrmlError) as error:
        dump(scene)
    assert str(error.value.first.location) == "made.wrl:3:5"
    assert error.value.first.code == "V317" and "field SFInt32 count" in str(error.value)


# 6. a lone CR ends a line, as CR, LF and CRLF all do in VRML97 -----------------------------


def test_a_diagnostic_after_lone_crs_is_on_its_line(tmp_path, capsys):
    path = tmp_path / "w.wrl"
    path.write_bytes(b"#VRML V2.0 utf8\n# a\r# b\r\nGroup { children [\r  Box { size 1 1 }\n] }\n")
    status, err = check(path, capsys)
    assert status == 1
    assert f"{path}:5:14: error: Box.size (SFVec3f): expected 3 numbers" in err
    assert "      Box { size 1 1 }\n" in err  # the line shown is that line


def test_a_windows_1252_byte_after_a_lone_cr_is_placed_on_its_line(tmp_path):
    path = tmp_path / "w.wrl"
    path.write_bytes(b'#VRML V2.0 utf8\r# old Mac\rWorldInfo { title "caf\xe9" }\n')
    (warning,) = vrmltools.load(path).diagnostics
    assert warning.code == "V104" and str(warning.location) == f"{path}:3:23"


def test_an_x3d_finding_after_a_lone_cr_is_on_its_line():
    data = b'<X3D>\r<Scene>\r\n  <Transform><Box size="1 1"/></Transform>\r</Scene></X3D>'
    with pytest.raises(VrmlError) as error:
        read_x3d(data, "t.x3d")
    assert str(error.value.first.location) == "t.x3d:3:14"


# 7. an unreadable file beside a world: why, in short, never its text ----------------------


def test_an_unreadable_file_outside_is_said_so_without_its_text(tmp_path, capsys):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "notes").write_text("root:x:0:0:root:/root\nsecret words here\n")
    (tmp_path / "b" / "bad.x3d").write_text('<X3D><Scene><Group class="hidden"></Scene></X3D>')
    world = tmp_path / "a" / "w.wrl"
    world.write_text(
        '#VRML V2.0 utf8\nInline { url "../b/notes" }\nEXTERNPROTO E [ ] "../b/bad.x3d"\n'
    )
    status, err = check(world, capsys, "--resolve", "--allow-outside")
    assert status == 0
    assert f"{world}:2:1: warning: cannot read notes: syntax error (notes:2:1, V200)" in err
    assert f"{world}:3:13: warning: cannot read bad.x3d: not well-formed XML (bad.x3d:1:" in err
    for text in ("root:x", "secret", "Group", "hidden"):
        assert text not in err


def test_a_reason_of_the_systems_own_is_kept():
    found = Diagnostic("V101", "cannot read file: Permission denied", Location("/x/y.wrl"))
    assert why_unreadable(found) == "cannot read file: Permission denied (V101)"


# 8. B110 at the joint whose OFFSET is past reach -----------------------------------------

RIG = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0 0
"""
MAP = "bvh_joint\thanim_joint\nHips\tHumanoidRoot\nLeftUpLeg\tl_hip\n"


def convert(tmp_path: Path, rig: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    source, table = tmp_path / "in.bvh", tmp_path / "map.tsv"
    source.write_text(rig)
    table.write_text(MAP)
    out = tmp_path / "out.wrl"
    args = ["bvh", str(source), "-o", str(out), "--map", str(table), "--scale", "1"]
    status = main(args)
    assert not out.exists() or status == 0
    return status, capsys.readouterr().err


@pytest.mark.parametrize(
    ("old", "new", "what"),
    [
        ("OFFSET 1 0 0", "OFFSET 2e9 0 0", "joint 'LeftUpLeg' (its OFFSET)"),
        ("OFFSET 0 -1 0", "OFFSET 0 -1e300 0", "the End Site of joint 'LeftUpLeg'"),
    ],
)
def test_an_offset_past_reach_is_b110_at_its_joint(tmp_path, capsys, old, new, what):
    status, err = convert(tmp_path, RIG.replace(old, new), capsys)
    assert status == 1
    assert f"in.bvh:6:9: error: {what} is past 1e+09 m" in err and "[B110]" in err
    assert "  JOINT LeftUpLeg\n" in err


def test_a_frame_past_reach_is_b110_naming_the_frame(tmp_path, capsys):
    rig = RIG.replace("0 0 0 0 0 0 0 0 0\n0 0 0", "0 0 0 0 0 0 0 0 0\n3e9 0 0")
    status, err = convert(tmp_path, rig, capsys)
    assert status == 1
    assert "in.bvh: error: frame 2 (the root's position or a rotation) is past" in err


# X3D output of a field of a type X3D has not --------------------------------------------


@pytest.mark.parametrize("encoding", ["xml", "classic"])
def test_x3d_refuses_a_field_of_a_type_x3d_has_not(tmp_path, capsys, encoding):
    world = tmp_path / "odd.wrl"
    world.write_text("#VRML V2.0 utf8\nPROTO P [ field SFFoo b 1 ] { Group { } }\nP { }\n")
    out = tmp_path / "odd.x3d"
    code = main(["x3d", str(world), "-o", str(out), "--encoding", encoding])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert "odd.wrl:2:" in err and "field b: X3D has no field type SFFoo [X129]" in err


def test_x3d_writes_an_mfimage_field_x3d_has(tmp_path):
    world = tmp_path / "images.wrl"
    world.write_text(
        "#VRML V2.0 utf8\nPROTO P [ field MFImage pictures [ ] ] { Group { } }\nP { }\n"
    )
    out = tmp_path / "images.x3d"
    assert main(["x3d", str(world), "-o", str(out)]) == 0
    assert 'type="MFImage" name="pictures"' in out.read_text()
