"""``vrmltools hanim``: exit codes, the summary, --json, --strict, --version."""

from __future__ import annotations

import json

import pytest

from corpus import CORPUS
from vrmltools.cli import main
from vrmltools.hanim.examples import EXAMPLES, apply
from vrmltools.hanim.figure import figure_text

NANCY = CORPUS / "hanim" / "freewrl" / "H-Anim" / "nancy_h-anim.wrl"


@pytest.fixture
def figures(tmp_path):
    good = tmp_path / "good.wrl"
    good.write_text(figure_text(1))
    warned = tmp_path / "warned.wrl"
    warned.write_text(apply(figure_text(1), EXAMPLES["H128"]))
    bad = tmp_path / "bad.wrl"
    bad.write_text(apply(figure_text(1), EXAMPLES["H161"]))
    return good, warned, bad


def test_conformant_figure_exits_0_with_a_summary(figures, capsys):
    good, _, _ = figures
    assert main(["hanim", str(good)]) == 0
    out = capsys.readouterr().out
    assert "humanoid 'synthetic' (DEF hanim_synthetic, PROTO Humanoid): conformant" in out
    assert "joints: 18, Level of Articulation 1; LOA 2 also needs 53" in out
    assert out.rstrip().endswith("1 files, 1 humanoids: 1 conformant, 0 errors, 0 warnings")


def test_errors_exit_1_with_located_lines_and_hints(figures, capsys):
    _, _, bad = figures
    assert main(["hanim", str(bad)]) == 1
    out = capsys.readouterr().out
    assert f"{bad}:" in out and "error: left Joint 'l_hip' lies at x=-0.2" in out
    assert "[H161]" in out and "hint: H-Anim figures face +Z" in out


def test_warnings_pass_unless_strict(figures):
    _, warned, _ = figures
    assert main(["hanim", str(warned)]) == 0
    assert main(["hanim", "--strict", str(warned)]) == 1


def test_json_is_one_object(figures, capsys):
    good, _, bad = figures
    assert main(["hanim", "--json", str(good), str(bad)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] is False and report["errors"] == 1
    first, second = report["files"]
    assert first["humanoids"][0]["loa"] == 1 and first["humanoids"][0]["conformant"]
    assert [d["code"] for d in second["diagnostics"]] == ["H161"]


def test_folders_are_walked(figures, capsys):
    good, _, _ = figures
    assert main(["hanim", str(good.parent)]) == 1  # bad.wrl is in the same folder
    assert "3 files, 3 humanoids: 2 conformant" in capsys.readouterr().out


def test_unreadable_file_exits_1_without_traceback(tmp_path, capsys):
    assert main(["hanim", str(tmp_path / "missing.wrl")]) == 1
    assert "[V101]" in capsys.readouterr().out


def test_other_versions_are_a_usage_error(figures, capsys):
    good, _, _ = figures
    assert main(["hanim", "--version", "2.0", str(good)]) == 2
    assert "H-Anim 2.0 is not supported" in capsys.readouterr().err


@pytest.mark.skipif(not NANCY.exists(), reason="../shared/corpus is absent")
def test_nancy_lists_her_animated_joints(capsys):
    assert main(["hanim", str(NANCY)]) == 0
    out = capsys.readouterr().out
    assert "animated joints: 17" in out
    assert "HumanoidRoot: 8 ROUTEs (rotation by OrientationInterpolator; translation by " in out


def test_a_humanoid_without_a_def_name_is_summarised_without_one(tmp_path, capsys):
    plain = tmp_path / "plain.wrl"
    plain.write_text(figure_text(1).replace("DEF hanim_synthetic Humanoid", "Humanoid"))
    assert main(["hanim", str(plain)]) == 0
    out = capsys.readouterr().out
    assert "humanoid 'synthetic' (PROTO Humanoid): conformant" in out and "DEF None" not in out


def test_a_humanoid_without_a_name_is_said_to_have_none(tmp_path, capsys):
    nameless = tmp_path / "nameless.wrl"
    nameless.write_text(figure_text(1).replace('  name "synthetic"\n', "", 1))
    main(["hanim", str(nameless)])
    assert (
        "humanoid without a name (DEF hanim_synthetic, PROTO Humanoid)" in capsys.readouterr().out
    )
