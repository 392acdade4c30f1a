"""``vrmltools x3d``: writes X3D to a file or stdout, never overwrites without --force, refuses
VRML 1.0 with the reader's located error, and takes X3D input as well."""

from __future__ import annotations

from lxml import etree

import vrmltools.cli


def run(argv, capsys):
    code = vrmltools.cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_writes_x3d_xml_to_stdout(tmp_path, capsys):
    source = tmp_path / "w.wrl"
    source.write_text("#VRML V2.0 utf8\nDEF B Shape { geometry Box { } }\n", encoding="utf-8")
    code, out, _ = run(["x3d", str(source)], capsys)
    assert code == 0
    assert etree.fromstring(out.encode()).find("Scene/Shape").get("DEF") == "B"


def test_refuses_vrml1_with_a_located_error(tmp_path, capsys):
    source = tmp_path / "old.wrl"
    source.write_text("#VRML V1.0 ascii\nSeparator { Cube { } }\n", encoding="utf-8")
    code, out, err = run(["x3d", str(source), "-o", str(tmp_path / "old.x3d")], capsys)
    assert code == 1 and out == ""
    assert f"{source}:1:1: error: VRML 1.0 is not supported" in err
    assert not (tmp_path / "old.x3d").exists()


def test_never_overwrites_without_force_nor_the_input(tmp_path, capsys):
    source = tmp_path / "w.wrl"
    source.write_text("#VRML V2.0 utf8\nGroup { }\n", encoding="utf-8")
    out = tmp_path / "w.x3d"
    out.write_text("keep", encoding="utf-8")
    assert run(["x3d", str(source), "-o", str(out)], capsys)[0] == 2
    assert out.read_text(encoding="utf-8") == "keep"
    assert run(["x3d", str(source), "-o", str(source), "--force"], capsys)[0] == 2
    assert run(["x3d", str(source), "-o", str(out), "--force"], capsys)[0] == 0
    assert out.read_bytes().startswith(b"<?xml")


def test_x3d_input_converts_too(tmp_path, capsys):
    source = tmp_path / "in.x3d"
    source.write_bytes(b"<X3D><Scene><Group DEF='G'/></Scene></X3D>")
    code, out, _ = run(["x3d", str(source), "--encoding", "classic"], capsys)
    assert code == 0 and "DEF G Group { }" in out


def test_an_empty_output_path_is_refused_not_standard_output(capsys):
    from pathlib import Path

    from vrmltools.cli import main

    example = Path(__file__).resolve().parents[1] / "corpus" / "examples" / "bouncing_ball.wrl"
    assert main(["x3d", str(example), "-o", ""]) == 2
    captured = capsys.readouterr()
    assert "the output path is empty" in captured.err and not captured.out


def test_radii_x3d_wants_above_zero_are_clamped_and_said_so(tmp_path, capsys):
    """The fuzz sweep's world: written schema-valid, each clamp a located X101 on stderr."""
    from x3d_schema import load_schema, validation_errors

    source = tmp_path / "radii.wrl"
    source.write_text(
        "#VRML V2.0 utf8\n"
        "Shape { geometry Cylinder { radius -1 } }\n"
        "Shape { geometry Sphere { radius 0 } }\n"
        "Shape { geometry Cone { bottomRadius -1 height 0 } }\n",
        encoding="utf-8",
    )
    target = tmp_path / "radii.x3d"
    code, _, err = run(["x3d", str(source), "-o", str(target)], capsys)
    assert code == 0
    assert [line.split(": warning: ")[0] for line in err.splitlines() if "[X101]" in line] == [
        f"{source}:2:18",
        f"{source}:3:18",
        f"{source}:4:18",
        f"{source}:4:18",
    ]
    root = etree.parse(str(target)).getroot()
    assert all(
        float(e.get("radius") or e.get("bottomRadius")) > 0
        for e in root.iter("Cylinder", "Sphere", "Cone")
    )
    schema = load_schema()
    if schema is not None:
        assert validation_errors(schema, root) == []
