"""Humanoids, their parts and the ROUTEs into their joints are found by interface."""

from __future__ import annotations

import pytest

import vrmltools
from corpus import CORPUS
from vrmltools.hanim import find_humanoids
from vrmltools.hanim.discovery import role_of
from vrmltools.hanim.examples import EXAMPLES, apply
from vrmltools.hanim.figure import figure_text
from vrmltools.spec.nodes import BUILTIN_NODES

ROBOT = CORPUS / "hanim" / "openhrp3" / "sample.wrl"


def test_parts_of_the_synthetic_figure_by_role():
    (humanoid,) = find_humanoids(vrmltools.parse(figure_text(2)))
    counts = {r: len(humanoid.of_role(r)) for r in ("Joint", "Segment", "Site", "Displacer")}
    assert counts == {"Joint": 71, "Segment": 71, "Site": 1, "Displacer": 0}
    knee = next(p for p in humanoid.of_role("Joint") if p.name == "l_knee")
    assert knee.parent_joint is not None and knee.parent_joint.name == "l_hip"


def test_builtin_nodes_play_no_role():
    assert all(role_of(spec) is None for spec in BUILTIN_NODES.values())


def test_a_use_in_the_tree_is_recorded_once_and_flagged():
    text = apply(figure_text(1), EXAMPLES["H136"])
    (humanoid,) = find_humanoids(vrmltools.parse(text))
    assert [p.name for p in humanoid.repeated] == ["l_ankle"]
    assert sum(p.name == "l_ankle" for p in humanoid.parts) == 1


def test_routes_into_joints_become_channels():
    route = (
        "DEF Clock TimeSensor { loop TRUE }\n"
        "DEF Swing OrientationInterpolator { key [ 0 1 ] keyValue [ 1 0 0 0, 1 0 0 1 ] }\n"
        "ROUTE Clock.fraction_changed TO Swing.set_fraction\n"
        "ROUTE Swing.value_changed TO hanim_l_elbow.set_rotation\n"
    )
    (humanoid,) = find_humanoids(vrmltools.parse(figure_text(1) + route))
    (channel,) = humanoid.channels
    assert (channel.joint, channel.field, channel.source, channel.source_type) == (
        "l_elbow",
        "rotation",
        "Swing",
        "OrientationInterpolator",
    )


@pytest.mark.skipif(not ROBOT.exists(), reason="../shared/corpus is absent")
def test_robot_sensors_are_not_taken_for_parts():
    (humanoid,) = find_humanoids(vrmltools.load(ROBOT))
    assert {p.node.type for p in humanoid.parts} == {"Joint", "Segment"}
    assert len(humanoid.of_role("Joint")) == 30
