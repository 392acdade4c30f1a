"""The command line: exit codes, --json, --force, atomic output, no tracebacks."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import pytest

from vrmltools.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "corpus" / "examples" / "bouncing_ball.wrl"
BAD = "#VRML V2.0 utf8\nTransform { translation 0 0 }\n"


def test_check_clean_file_exits_0(capsys):
    assert main(["check", str(EXAMPLE)]) == 0
    assert "0 errors" in capsys.readouterr().out


def test_check_errors_exit_1_with_located_lines(tmp_path, capsys):
    bad = tmp_path / "bad.wrl"
    bad.write_text(BAD)
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert f"{bad}:2:25: error: Transform.translation (SFVec3f): expected 3 numbers" in out


def test_check_strict_fails_on_warnings(tmp_path):
    warn = tmp_path / "warn.wrl"
    warn.write_text("Group { }\n")  # no header: a warning
    assert main(["check", str(warn)]) == 0
    assert main(["check", "--strict", str(warn)]) == 1


def test_check_json(tmp_path, capsys):
    bad = tmp_path / "bad.wrl"
    bad.write_text(BAD)
    main(["check", "--json", str(bad)])
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] is False and report["errors"] == 1
    (diag,) = report["files"][0]["diagnostics"]
    assert (diag["code"], diag["line"], diag["column"]) == ("V303", 2, 25)


def test_usage_errors_exit_2(tmp_path, capsys):
    assert main(["check", str(tmp_path)]) == 2  # no VRML files
    assert "no VRML files" in capsys.readouterr().err


def test_fmt_never_overwrites_without_force(tmp_path):
    out = tmp_path / "out.wrl"
    out.write_text("keep")
    assert main(["fmt", str(EXAMPLE), "-o", str(out)]) == 2
    assert out.read_text() == "keep"
    assert main(["fmt", str(EXAMPLE), "-o", str(out), "--force"]) == 0
    assert out.read_text().startswith("#VRML V2.0 utf8\n# bouncing_ball.wrl")


def test_fmt_refuses_to_overwrite_its_input(tmp_path):
    world = tmp_path / "w.wrl"
    world.write_text(EXAMPLE.read_text())
    assert main(["fmt", str(world), "-o", str(world), "--force"]) == 2
    assert world.read_text() == EXAMPLE.read_text()


def test_fmt_of_bad_file_writes_nothing(tmp_path, capsys):
    bad, out = tmp_path / "bad.wrl", tmp_path / "out.wrl"
    bad.write_text(BAD)
    assert main(["fmt", str(bad), "-o", str(out)]) == 1
    assert not out.exists()
    assert capsys.readouterr().err.startswith(f"{bad}:2:25: error:")


def test_info_json_keeps_the_warnings_on_stderr(tmp_path, capsys):
    warn = tmp_path / "warn.wrl"
    warn.write_text("Group { }\n")  # no header: a warning
    assert main(["info", "--json", str(warn)]) == 0
    said = capsys.readouterr()
    assert json.loads(said.out)["node_types"] == {"Group": 1}
    assert f"{warn}:1:1: warning:" in said.err


def test_info_json_counts(capsys):
    assert main(["info", "--json", str(EXAMPLE)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["interpolators"] == 4 and info["timesensors"] == 1 and info["routes"] == 6
    assert info["protos"] == ["Tile"] and "Ball" in info["defs"]
    assert info["node_types"]["Tile"] == 2


def test_console_entry_point_and_module_run_without_traceback(tmp_path):
    bad = tmp_path / "bad.wrl"
    bad.write_text(BAD)
    run = subprocess.run(
        [sys.executable, "-m", "vrmltools", "check", str(bad)], capture_output=True, text=True
    )
    assert run.returncode == 1 and "Traceback" not in run.stderr + run.stdout


def test_check_of_a_folder_reads_vrml_and_x3d_files(tmp_path, capsys):
    (tmp_path / "a.wrl").write_text("#VRML V2.0 utf8\nShape { }\n")
    (tmp_path / "b.x3d").write_text(
        '<?xml version="1.0"?>\n<X3D profile="Interchange" version="3.3"><Scene>'
        "<Shape/></Scene></X3D>\n"
    )
    (tmp_path / "notes.txt").write_text("not a world")
    assert main(["check", str(tmp_path)]) == 0
    assert "2 files checked" in capsys.readouterr().out


def test_building_the_parser_loads_no_feature_implementation():
    # every command builds the whole parser; start-up time counts on small files
    code = (
        "import sys; from vrmltools.cli import build_parser; build_parser(); "
        "heavy = ['lxml', 'vrmltools.hanim.checker', 'vrmltools.mocap.convert', "
        "'vrmltools.x3d.writer', 'vrmltools.stream.pack', 'vrmltools.shcm.rd']; "
        "print([m for m in heavy if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_split_findings_about_the_whole_stream_name_the_file(tmp_path, capsys):
    world = tmp_path / "ball.wrl"
    world.write_text(EXAMPLE.read_text())
    assert main(["split", str(world), "-o", str(tmp_path / "out"), "--duration", "1"]) == 0
    err = capsys.readouterr().err
    assert err and all(line.startswith(f"{world}: warning:") for line in err.splitlines())


def test_v402_points_at_the_name_not_defined(tmp_path, capsys):
    path = tmp_path / "r.wrl"
    path.write_text(
        "#VRML V2.0 utf8\nDEF T TimeSensor { }\nROUTE T.fraction_changed TO X.set_fraction\n"
    )
    assert main(["check", str(path)]) == 1
    assert f"{path}:3:29: error: ROUTE names X" in capsys.readouterr().out


def test_outputs_to_a_device_need_no_force_and_allow_outside_needs_resolve(capsys):
    assert main(["fmt", str(EXAMPLE), "-o", "/dev/null"]) == 0
    assert main(["check", "--allow-outside", str(EXAMPLE.parent)]) == 2
    assert "--allow-outside is for --resolve" in capsys.readouterr().err


def test_info_json_gives_one_object_even_for_a_file_with_errors(tmp_path, capsys):
    path = tmp_path / "bad.wrl"
    path.write_text("#VRML V2.0 utf8\nGroup { children [\n")
    assert main(["info", "--json", str(path)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["errors"] == 1 and report["diagnostics"][0]["code"] == "V202"


def test_diff_says_why_a_channel_of_one_file_is_not_compared(tmp_path, capsys):
    good = EXAMPLE.read_text()
    assert "key [ 0, 0.5, 1 ]" in good
    bad = tmp_path / "bad.wrl"
    bad.write_text(good.replace("key [ 0, 0.5, 1 ]", "key [ 0, 1, 0.5 ]", 1))
    main(["diff", str(EXAMPLE), str(bad)])
    captured = capsys.readouterr()
    assert f"{bad}:" in captured.err and "[S101]" in captured.err
    assert "is not compared: its keys are not non-decreasing" in captured.err
    assert "stays in the structure" not in captured.err  # split's words, not diff's
    assert "in one file only" in captured.out


def test_diff_compares_a_keyless_interpolator_as_the_field_it_leaves_held(tmp_path, capsys):
    """A rate level decodes a channel dropped in every packet to an Interpolator without
    keys: diff measures the other file's channel against the value the field keeps, so it
    does not also say that the channel is not compared; a keyless one with no namesake in
    the other file still gets its note."""
    good = EXAMPLE.read_text()
    spin = "key [ 0, 0.5, 1 ]\n  keyValue [ 0 1 0 0, 0 1 0 3.14159, 0 1 0 6.28318 ]"
    assert spin in good
    dropped = tmp_path / "dropped.wrl"
    dropped.write_text(good.replace(spin, "key [ ]\n  keyValue [ ]"))
    main(["diff", str(EXAMPLE), str(dropped)])
    captured = capsys.readouterr()
    assert "missing in B" in captured.out and "(Spin): B holds the field's value" in captured.out
    assert "S101" not in captured.err
    main(["diff", str(dropped), str(EXAMPLE)])  # the other way round: Spin only in B
    captured = capsys.readouterr()
    assert "(Spin): A holds the field's value" in captured.out and "S101" not in captured.err
    main(["diff", str(dropped), str(dropped)])  # nothing measures Spin: the note stays
    assert "OrientationInterpolator Spin is not compared: it has no keys" in capsys.readouterr().err


@pytest.mark.parametrize(
    "command",
    [
        ["fmt", str(EXAMPLE), "-o", "{out}"],
        ["x3d", str(EXAMPLE), "-o", "{out}"],
        ["bvh", "clip.bvh", "-o", "{out}"],
        ["diff", str(EXAMPLE), str(EXAMPLE), "--plot", "{out}"],
    ],
    ids=["fmt", "x3d", "bvh", "diff-plot"],
)
def test_an_output_below_a_file_is_refused_before_any_work(tmp_path, capsys, command):
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    out = str(blocker / "sub" / "out.wrl")
    assert main([part.replace("{out}", out) for part in command]) == 2
    assert f"{blocker} is a file, not a folder" in capsys.readouterr().err
    missing = str(tmp_path / "nowhere" / "out.wrl")
    assert main([part.replace("{out}", missing) for part in command]) == 2
    assert f"the folder {tmp_path / 'nowhere'} does not exist" in capsys.readouterr().err


@pytest.mark.parametrize(
    "content",
    [b"", b"\xef\xbb\xbf", b" \n\t\n", gzip.compress(b"")],
    ids=["0-bytes", "bom", "blank", "gzip"],
)
def test_an_empty_file_is_an_error_not_a_world(tmp_path, capsys, content):
    empty = tmp_path / "empty.wrl"
    empty.write_bytes(content)
    assert main(["info", str(empty)]) == 1
    assert f"{empty}:1:1: error: the file is empty [V109]" in capsys.readouterr().err
    assert main(["fmt", str(empty), "-o", str(tmp_path / "out.wrl")]) == 1
    assert not (tmp_path / "out.wrl").exists()
    assert main(["split", str(empty), "-o", str(tmp_path / "split")]) == 1
    assert not (tmp_path / "split").exists()


def test_a_world_of_only_its_header_is_an_empty_world(tmp_path):
    header_only = tmp_path / "header.wrl"
    header_only.write_bytes(b"\xef\xbb\xbf#VRML V2.0 utf8\n")
    assert main(["info", str(header_only)]) == 0


@pytest.mark.parametrize("command", ["fmt", "x3d"])
def test_dash_as_output_is_standard_output(tmp_path, monkeypatch, capsys, command):
    monkeypatch.chdir(tmp_path)
    assert main([command, str(EXAMPLE), "-o", "-"]) == 0
    assert capsys.readouterr().out.startswith(("#VRML V2.0 utf8", "<?xml"))
    assert not (tmp_path / "-").exists()


def test_ctrl_c_while_the_cli_loads_ends_quietly(monkeypatch):
    """Python takes a few tenths of a second to load the parser and numpy; a Ctrl-C then
    exits 130 like one later, not with a traceback."""
    import vrmltools.entry

    class Interrupt:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name == "vrmltools.cli":
                raise KeyboardInterrupt
            return None

    monkeypatch.delitem(sys.modules, "vrmltools.cli")
    monkeypatch.setattr(sys, "meta_path", [Interrupt(), *sys.meta_path])
    assert vrmltools.entry.main(["--version"]) == 130


def test_the_package_exports_what_it_lists():
    """Each name comes from its module when first used, and the names the type checkers
    are shown (the TYPE_CHECKING imports) are the same, from the same modules."""
    import ast
    import importlib

    import vrmltools

    for name, home in vrmltools._HOMES.items():
        assert getattr(vrmltools, name) is getattr(importlib.import_module(home), name)
    tree = ast.parse(Path(vrmltools.__file__).read_text())
    (block,) = [n for n in tree.body if isinstance(n, ast.If)]
    shown = {a.name: i.module for i in block.body if isinstance(i, ast.ImportFrom) for a in i.names}
    assert shown == vrmltools._HOMES


def test_reports_go_to_stdout_and_other_commands_diagnostics_to_stderr(tmp_path, capsys):
    """check and hanim print findings as their report; the rest keep stdout for results,
    so `vrmltools fmt IN > OUT` never writes a warning into the world."""
    odd = tmp_path / "odd.wrl"
    odd.write_text("#VRML V2.0 utf8\nTransform { foo 1 }\n")
    warning = f"{odd}:2:13: warning: Transform has no field foo; kept as written [V302]"
    for command in (["check"], ["hanim"]):
        assert main([*command, str(odd)]) == 0
        out, err = capsys.readouterr()
        assert warning in out and err == ""
    for command in (["info"], ["fmt"], ["x3d"]):
        assert main([*command, str(odd)]) == 0
        out, err = capsys.readouterr()
        assert warning in err and "V302" not in out


def test_every_json_report_is_one_object_naming_its_inputs(tmp_path, capsys):
    """The README's promise: one JSON object per run, its inputs named in it."""
    assert main(["split", str(EXAMPLE), "-o", str(tmp_path / "o")]) == 0
    vas = str(tmp_path / "o" / "bouncing_ball.vas")
    ball = str(EXAMPLE)
    runs = {
        ("check", ball): ("files", [ball]),
        ("hanim", ball): ("files", [ball]),
        ("info", ball): ("file", ball),
        ("priorities", ball): ("file", ball),
        ("stream-info", vas): ("file", vas),
        ("diff", ball, ball): ("a", ball),
    }
    for argv, (key, value) in runs.items():
        capsys.readouterr()
        main([argv[0], "--json", *argv[1:]])
        report = json.loads(capsys.readouterr().out)
        assert isinstance(report, dict), argv
        named = [f["file"] for f in report[key]] if key == "files" else report[key]
        assert named == value, argv


def test_a_json_report_is_one_object_even_when_the_input_cannot_be_read(tmp_path, capsys):
    broken = tmp_path / "broken.wrl"
    broken.write_text("#VRML V2.0 utf8\nTransform {")
    missing = str(tmp_path / "missing.vas")
    runs = [
        (["info", str(broken)], "file"),
        (["priorities", str(broken)], "file"),
        (["diff", str(broken), str(broken)], "a"),
        (["stream-info", missing], "file"),
    ]
    for argv, key in runs:
        capsys.readouterr()
        assert main([argv[0], "--json", *argv[1:]]) == 1
        report = json.loads(capsys.readouterr().out)
        assert report[key] in (str(broken), missing) and report["errors"], argv


HOSTILE = (
    "#VRML V2.0 utf8\n"
    'WorldInfo { title "\x1b[2J\x1b]0;pwned\x07" info [ "a\rb" ] }\n'
    "Shape {\r geometry Box { size -1 1 1 } }  # a lone CR, then a bad size\n"
    'Anchor { description "\x1b[31m\x9b1m" url "\x1b[0m" children [ Sphere { radius 0 } ] }\n'
)


def test_reports_show_an_inputs_control_characters_as_visible_ones(tmp_path, capsys):
    # printed as they are, an ESC would command the user's terminal and a CR overwrite the
    # line; shown one for one, the caret stays under its column
    world = tmp_path / "hostile.wrl"
    world.write_bytes(HOSTILE.encode("utf-8"))
    for command in (["check"], ["info"], ["hanim"], ["fmt", "-o", str(tmp_path / "o.wrl")]):
        main([*command, str(world)])
        out, err = capsys.readouterr()
        controls = {c for c in out + err if ord(c) < 0x20 and c not in "\n\t"}
        assert not controls and not any(0x7F <= ord(c) < 0xA0 for c in out + err), command
    main(["check", str(world)])
    lines = capsys.readouterr().out.splitlines()
    at = next(i for i, line in enumerate(lines) if "Box.size" in line)
    column = int(lines[at].split(":")[2])
    assert lines[at + 1][4:].startswith(" geometry Box")  # a lone CR ends a line, as LF does
    assert lines[at + 2].index("^") - 4 == column - 1 and lines[at + 1][3 + column] == "B"
    # the data itself is kept: fmt writes the title's ESC back as it was
    assert "\x1b[2J" in (tmp_path / "o.wrl").read_text(encoding="utf-8")
