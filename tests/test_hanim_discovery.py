"""Humanoids, their parts and the ROUTEs into their joints are found by interface."""

from __future__ import annotations

import pytest

import vrmltools
from corpus import CORPUS
from vrmltools.hanim import check_humanoids, find_humanoids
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


def test_a_humanoid_in_a_wrapper_protos_body_is_found_with_its_routes():
    text = figure_text(1)
    at = text.index("DEF hanim_synthetic Humanoid")
    route = (
        "DEF Clock TimeSensor { loop TRUE }\n"
        "DEF Swing OrientationInterpolator { key [ 0 1 ] keyValue [ 1 0 0 0, 1 0 0 1 ] }\n"
        "ROUTE Clock.fraction_changed TO Swing.set_fraction\n"
        "ROUTE Swing.value_changed TO hanim_l_elbow.set_rotation\n"
    )
    wrapped = text[:at] + "PROTO Avatar [ ] { Group { children [\n" + text[at:] + "] }\n"
    wrapped += route + "}\nAvatar { } Avatar { }\n"
    (humanoid,) = find_humanoids(vrmltools.parse(wrapped))  # once, though instanced twice
    assert humanoid.proto == "Avatar" and humanoid.label == "humanoid 'synthetic' in PROTO Avatar"
    assert len(humanoid.of_role("Joint")) == 18
    assert [(c.joint, c.source) for c in humanoid.channels] == [("l_elbow", "Swing")]
    (report,) = check_humanoids(vrmltools.parse(wrapped)).humanoids
    assert report.conformant and report.as_dict()["in_proto"] == "Avatar"


def test_a_site_proto_with_an_item_of_its_own_is_still_a_site():
    text = (
        "#VRML V2.0 utf8\n"
        'PROTO Site [ exposedField SFString name "" exposedField SFVec3f translation 0 0 0\n'
        "  exposedField MFNode children [ ] exposedField SFFloat markerSize 1 ]\n"
        "  { Transform { translation IS translation children IS children } }\n"
        'PROTO Marker [ exposedField SFString name "" exposedField SFVec3f translation 0 0 0\n'
        "  exposedField SFFloat markerSize 1 ] { Transform { translation IS translation } }\n"
        "Site { } Marker { }\n"
    )
    site, marker = vrmltools.parse(text).nodes
    assert role_of(site.spec) == "Site"
    assert role_of(marker.spec) is None  # a PROTO of another name is judged by its items
