"""diff: per-channel and world-space joint errors between two worlds, for people and CI."""

from __future__ import annotations

import importlib.util
import json
import math

import numpy as np
import pytest
from streamcases import SMALL

import vrmltools
from vrmltools.anim.diff import diff_scenes, format_diff, rotation_error_degrees
from vrmltools.cli import main

# Arm turns about y at the origin, its child Hand sits 2 units out along x.
ARM = """#VRML V2.0 utf8
DEF Body Transform { children [
  DEF Arm Transform { children DEF Hand Transform { translation 2 0 0 } }
] }
DEF Clock TimeSensor { cycleInterval 4 loop TRUE }
DEF Swing OrientationInterpolator { key [ 0 0.5 1 ] keyValue [ 0 1 0 0, 0 1 0 ANGLE, 0 1 0 0 ] }
DEF Lift PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 0 1 0 ] }
ROUTE Clock.fraction_changed TO Swing.set_fraction
ROUTE Swing.value_changed TO Arm.set_rotation
ROUTE Clock.fraction_changed TO Lift.set_fraction
ROUTE Lift.value_changed TO Body.set_translation
"""


def arm(angle: float) -> vrmltools.Scene:
    return vrmltools.parse(ARM.replace("ANGLE", repr(angle)))


def test_identical_worlds_have_zero_error():
    report = diff_scenes(arm(1.0), arm(1.0))
    assert report.passed
    assert [c.max_error for c in report.channels] == [0.0, 0.0]
    assert report.summary["max_joint_error"] == 0.0


def test_a_rotation_off_by_one_degree_shows_in_the_channel_and_down_the_chain():
    report = diff_scenes(arm(1.0), arm(1.0 + math.radians(1.0)))
    swing = next(c for c in report.channels if c.channel.interpolator == "Swing")
    assert swing.unit == "degrees"
    assert swing.max_error == pytest.approx(1.0, abs=1e-9)  # at the middle key
    assert not report.passed
    (joints,) = report.joints
    assert joints.hierarchy == "Body" and joints.joints == 3
    # the hand, 2 units from the axis, moves along a chord of 1 degree
    assert joints.as_dict()["max"] == pytest.approx(2 * 2 * math.sin(math.radians(0.5)), rel=1e-6)


def test_rotation_error_is_the_angle_between_rotations():
    a = np.array([[0, 0, 1, 0.0], [1, 0, 0, math.pi]])
    b = np.array([[0, 0, 1, 0.1], [-1, 0, 0, math.pi]])  # the same half turn, axis flipped
    assert rotation_error_degrees(a, b) == pytest.approx([math.degrees(0.1), 0.0], abs=1e-9)


def test_cli_json_has_the_documented_shape(tmp_path, capsys):
    a, b = tmp_path / "a.wrl", tmp_path / "b.wrl"
    a.write_text(ARM.replace("ANGLE", "1"))
    b.write_text(
        ARM.replace("ANGLE", "1.5").replace(
            "ROUTE Clock.fraction_changed TO Lift.set_fraction\n", ""
        )
    )
    assert main(["diff", "--json", str(a), str(b)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"a", "b", "channels", "joints", "missing", "summary"}
    assert (report["a"], report["b"]) == (str(a), str(b))
    assert set(report["channels"][0]) == {
        "object",
        "field",
        "interpolator",
        "type",
        "max_error",
        "mean_error",
        "unit",
    }
    assert report["channels"][0]["object"] == "Arm"
    (missing,) = report["missing"]  # B holds Body where it is: 0 0 0 against a lift of 1
    assert (
        missing.items()
        >= {
            "object": "Body",
            "field": "translation",
            "interpolator": "Lift",
            "only_in": "A",
            "unit": "scene units",
            "passed": False,
        }.items()
    )
    assert missing["max_error"] == pytest.approx(1.0, abs=2e-3)
    assert missing["mean_error"] == pytest.approx(0.5, abs=2e-3)
    assert set(report["joints"][0]) >= {"kind", "max", "mean", "p99"}
    assert set(report["summary"]) == {
        "max_rotation_error_deg",
        "max_value_error",
        "max_joint_error",
        "max_site_error",
        "passed",
    }
    assert report["summary"]["passed"] is False
    assert report["summary"]["max_rotation_error_deg"] == pytest.approx(math.degrees(0.5))
    # the summary's maxima count the missing channel's held error too
    assert report["summary"]["max_value_error"] == pytest.approx(1.0, abs=2e-3)


def test_a_channel_the_other_world_lacks_is_measured_against_the_value_it_holds():
    """A decoded level that dropped a channel in every packet shows its field's own value:
    diff measures that, and a held value within tolerance passes."""
    still = ARM.replace("keyValue [ 0 0 0, 0 1 0 ]", "keyValue [ 0 0 0, 0 0 0 ]")
    unrouted = still.replace("ROUTE Lift.value_changed TO Body.set_translation\n", "")
    report = diff_scenes(
        vrmltools.parse(still.replace("ANGLE", "1")),
        vrmltools.parse(unrouted.replace("ANGLE", "1")),
    )
    (missing,) = report.missing
    assert missing["max_error"] == 0.0 and missing["passed"] is True
    assert report.passed
    moved = unrouted.replace("DEF Body Transform {", "DEF Body Transform { translation 0 0 0.5")
    report = diff_scenes(
        vrmltools.parse(still.replace("ANGLE", "1")), vrmltools.parse(moved.replace("ANGLE", "1"))
    )
    assert report.missing[0]["max_error"] == pytest.approx(0.5) and not report.passed
    text = format_diff(report)
    assert "missing in B: Body.translation (Lift): B holds the field's value, max 0.5" in text
    assert f"{len(report.channels)} channels in both and 1 in one file only: " in text


def test_cli_tolerances_decide_the_exit_code(tmp_path, capsys):
    a, b = tmp_path / "a.wrl", tmp_path / "b.wrl"
    a.write_text(ARM.replace("ANGLE", "1"))
    b.write_text(ARM.replace("ANGLE", "1.001"))
    assert main(["diff", str(a), str(b)]) == 1
    assert "OVER Arm.rotation (Swing, rotation)" in capsys.readouterr().out
    assert main(["diff", str(a), str(b), "--angle-tolerance", "0.1", "--tolerance", "0.01"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("passed")


def test_plot_needs_matplotlib(tmp_path, capsys):
    a = tmp_path / "a.wrl"
    a.write_text(SMALL)
    png = tmp_path / "e.png"
    code = main(["diff", str(a), str(a), "--plot", str(png)])
    if importlib.util.find_spec("matplotlib") is None:
        assert code == 2 and not png.exists()
        assert "--plot needs matplotlib" in capsys.readouterr().err
    else:
        assert code == 0 and png.read_bytes().startswith(b"\x89PNG")


def test_plot_format_follows_the_name(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    a = tmp_path / "a.wrl"
    a.write_text(SMALL)
    svg, odd = tmp_path / "e.svg", tmp_path / "e.xyz"
    assert main(["diff", str(a), str(a), "--plot", str(svg)]) == 0
    assert b"<svg" in svg.read_bytes()[:400]
    assert main(["diff", str(a), str(a), "--plot", str(odd)]) == 2 and not odd.exists()
    assert "no image format of that name" in capsys.readouterr().err


def humanoid_arm(angle: float) -> vrmltools.Scene:
    """An H-Anim arm: the shoulder turns about y, the elbow 1 m out along x, a fingertip
    Site 1 m beyond it."""
    from importlib.resources import files

    protos = files("vrmltools.mocap").joinpath("hanim_protos.wrl").read_text(encoding="utf-8")
    body = """
DEF Hum Humanoid { name "arm" humanoidBody [
  DEF hanim_l_shoulder Joint { name "l_shoulder" children [
    DEF hanim_l_elbow Joint { name "l_elbow" center 1 0 0 children [
      DEF hanim_l_middle_distal_tip Site { name "l_middle_distal_tip" translation 2 0 0 }
    ] }
  ] }
] }
DEF Clock TimeSensor { cycleInterval 4 loop TRUE }
DEF Swing OrientationInterpolator { key [ 0 0.5 1 ] keyValue [ 0 1 0 0, 0 1 0 ANGLE, 0 1 0 0 ] }
ROUTE Clock.fraction_changed TO Swing.set_fraction
ROUTE Swing.value_changed TO hanim_l_shoulder.set_rotation
"""
    return vrmltools.parse(protos + body.replace("ANGLE", repr(angle)))


def test_a_humanoids_sites_are_reported_apart_from_its_joints():
    report = diff_scenes(humanoid_arm(1.0), humanoid_arm(1.5))
    joints, sites = report.joints
    # the named Transform-like points: the Humanoid itself and its two Joints
    assert (joints.hierarchy, joints.kind, joints.joints) == ("Hum", "joints", 3)
    assert (sites.hierarchy, sites.kind, sites.joints) == ("Hum", "sites", 1)
    # half a radian at the shoulder: the elbow 1 m out, the fingertip 2 m out
    chord = 2 * math.sin(0.25)
    assert joints.as_dict()["max"] == pytest.approx(chord, rel=1e-3)
    assert sites.as_dict()["max"] == pytest.approx(2 * chord, rel=1e-3)
    assert report.summary["max_joint_error"] == pytest.approx(chord, rel=1e-3)
    assert report.summary["max_site_error"] == pytest.approx(2 * chord, rel=1e-3)
    text = format_diff(report)
    assert "\njoints Hum (3): max 0.495" in text and "\nsites Hum (1): max 0.99" in text
    assert "max joint error 0.495, max site error 0.99: FAILED" in text
