"""Local, Global and Final Priority on one log scale, and the --priorities rule file."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vrmltools
from vrmltools.anim.channels import extract
from vrmltools.errors import VrmlError
from vrmltools.mocap.skeletons import hanim_parents
from vrmltools.shcm.priority import (
    BODY_EXTENT_M,
    HANIM_MAX_DEPTH,
    LEAF_EXTENT_M,
    MAX_PRIORITY,
    MAX_RULES_BYTES,
    ChannelPlace,
    apply_priority_rules,
    chain_lengths,
    final_priority,
    format_priority_table,
    global_priority,
    hanim_depths,
    joint_depths,
    local_priority,
    packet_distance,
    parse_priority_rules,
    priority_table,
    rd_weight,
    read_priority_rules,
)
from vrmltools.shcm.scene import scene_priorities


def lp_of(joint: str) -> float:
    return local_priority(hanim_depths()[joint])


def test_local_priority_falls_from_root_to_fingers():
    chain = ["HumanoidRoot", "vl5", "vt1", "l_shoulder", "l_elbow", "l_wrist", "l_index3"]
    lps = [lp_of(j) for j in chain]
    assert lps == sorted(lps, reverse=True) and len(set(lps)) == len(lps)
    assert lp_of("HumanoidRoot") == pytest.approx(math.log(BODY_EXTENT_M))
    assert local_priority(HANIM_MAX_DEPTH) == pytest.approx(math.log(LEAF_EXTENT_M))
    assert lp_of("l_hip") > lp_of("l_knee") > lp_of("l_ankle") > lp_of("l_metatarsal")


def test_depths_agree_with_the_hanim_tree():
    parents, depths = hanim_parents(), hanim_depths()
    for joint, parent in parents.items():
        assert depths[joint] == (0 if not parent else depths[parent] + 1)


def test_non_standard_joints_sit_below_their_parent():
    tree = {"HumanoidRoot": "", "LHipJoint": "HumanoidRoot", "l_hip": "LHipJoint", "tip": "l_wrist"}
    depths = joint_depths(tree)
    assert depths["LHipJoint"] == 1 and depths["l_hip"] == 2 and depths["tip"] == 23
    assert joint_depths({"Kettle": "", "Lid": "Kettle"}) == {"Kettle": 0, "Lid": 1}
    with pytest.raises(ValueError, match="cycle"):
        joint_depths({"a": "b", "b": "a"})


def test_global_priority_is_minus_ln_distance():
    assert global_priority(1.0) == 0.0
    assert math.copysign(1.0, global_priority(1.0)) == 1.0  # the table shows 0.00, not -0.00
    assert global_priority(2.0) - global_priority(30.0) == pytest.approx(math.log(15))
    assert global_priority(0.0) == global_priority(0.1)  # the near floor


def test_final_priority_is_the_log_visual_angle():
    # the root of a figure at 2 m against a wrist at 2 m and the root of one at 30 m
    near_root = final_priority(lp_of("HumanoidRoot"), global_priority(2))
    assert near_root == pytest.approx(math.log(BODY_EXTENT_M / 2))
    assert near_root > final_priority(lp_of("l_wrist"), global_priority(2))
    assert near_root > final_priority(lp_of("HumanoidRoot"), global_priority(30))


def test_packet_distance_is_the_nearest_moment():
    path = np.array([[0, 0, 10.0], [0, 0, 4.0], [0, 0, 6.0]])
    assert packet_distance(np.zeros(3), path) == 4.0


def test_chain_lengths_and_weights():
    parents = {
        "HumanoidRoot": "",
        "l_shoulder": "HumanoidRoot",
        "l_elbow": "l_shoulder",
        "l_wrist": "l_elbow",
    }
    centers = {
        "HumanoidRoot": [0, 1, 0],
        "l_shoulder": [0.2, 1.4, 0],
        "l_elbow": [0.5, 1.4, 0],
        "l_wrist": [0.75, 1.4, 0],
    }
    lengths = chain_lengths(parents, centers)
    assert lengths["l_elbow"] == pytest.approx(0.25) and lengths["l_shoulder"] == pytest.approx(
        0.55
    )
    assert lengths["l_wrist"] == LEAF_EXTENT_M
    assert rd_weight("rotation", 2.0, 0.55) == pytest.approx(0.275)
    assert rd_weight("vector", 4.0) == pytest.approx(0.25)
    assert rd_weight("rotation", 1.0, lp=math.log(0.3)) == pytest.approx(0.3)


RULES = """\
# corrections after the paper's Data Conversion Tool
hanim_*        =5
*wrist*        -2.5   # hands matter less here
Kettle.*       +1
"""


def test_rules_set_then_offset_in_file_order():
    rules = parse_priority_rules(RULES, "p.txt")
    fp = {1: 0.0, 2: 0.5, 3: 2.0}
    names = {1: ["hanim_l_wrist", "Mimi/hanim_l_wrist"], 2: ["Kettle.translation"], 3: ["Lamp"]}
    out, warnings = apply_priority_rules(fp, names, rules)
    assert out == {1: 2.5, 2: 1.5, 3: 2.0} and warnings == []
    assert rules[1].location.line == 3 and rules[1].op == "+" and rules[1].value == -2.5


def test_a_set_priority_may_be_negative_as_final_priorities_are():
    rules = parse_priority_rules("Slipper* =-6\nKettle* = +2\n*wrist* = -1.5\n", "p.txt")
    assert [(r.op, r.value) for r in rules] == [("=", -6.0), ("=", 2.0), ("=", -1.5)]


def test_final_priority_stays_within_bounds_whatever_the_rules_add():
    rules = parse_priority_rules("a +100\n" * 9, "p.txt")
    out, _ = apply_priority_rules({1: 3.0}, {1: ["a"]}, rules)
    assert out == {1: MAX_PRIORITY}


def test_a_rule_matching_nothing_is_a_located_warning():
    rules = parse_priority_rules("\n  nothing_here +1\n", "p.txt")
    _, warnings = apply_priority_rules({1: 0.0}, {1: ["a"]}, rules)
    assert [str(w).splitlines()[0] for w in warnings] == [
        "p.txt:2:3: warning: rule 'nothing_here' matches no channel [S152]"
    ]


@pytest.mark.parametrize(
    ("text", "code", "where"),
    [
        ("hanim_l_wrist\n", "S150", "p.txt:1:1"),
        ("ok =1\n  hanim_* x5\n", "S151", "p.txt:2:11"),
        ("a =\n", "S151", "p.txt:1:3"),
        ("a +1e3x\n", "S151", "p.txt:1:3"),
        ("a =710\n", "S151", "p.txt:1:3"),  # e^710 overflows a float
        ("a =5\x0c b =x\n", "S151", "p.txt:1:3"),  # a form feed ends no line
        ("a =1\rb =y\n", "S151", "p.txt:2:3"),  # a CR does
        ("a =1\u2028 =y\n", "S151", "p.txt:1:3"),  # U+2028 does not
        ("a +1e400\n", "S151", "p.txt:1:3"),
        ("a -inf\n", "S151", "p.txt:1:3"),
    ],
)
def test_malformed_rules_are_located_errors(text, code, where):
    with pytest.raises(VrmlError) as error:
        parse_priority_rules(text, "p.txt")
    assert error.value.first.code == code and str(error.value.location) == where


def test_read_rules_from_a_file(tmp_path):
    path = tmp_path / "prio.txt"
    path.write_text("*pinky* -1\n", encoding="utf-8")
    assert read_priority_rules(str(path))[0].pattern == "*pinky*"
    with pytest.raises(VrmlError):
        read_priority_rules(str(tmp_path / "missing.txt"))


def test_priority_table_orders_by_final_priority_and_marks_corrections():
    places = [
        ChannelPlace(1, ("Far/hanim_HumanoidRoot",), 0, 30.0),
        ChannelPlace(2, ("Near/hanim_HumanoidRoot",), 0, 2.0),
        ChannelPlace(3, ("Near/hanim_l_wrist",), 22, 2.0),
    ]
    rules = parse_priority_rules("Far/* +4\n", "p.txt")
    rows, warnings = priority_table(places, rules)
    assert [r.id for r in rows] == [1, 2, 3] and warnings == []
    assert rows[0].fp == pytest.approx(math.log(1.8 / 30) + 4) and rows[0].corrected
    assert not rows[1].corrected and rows[1].as_dict()["gp"] == pytest.approx(-math.log(2))
    text = format_priority_table(rows)
    assert text.splitlines()[0].split() == [
        "channel",
        "name",
        "depth",
        "distance",
        "LP",
        "GP",
        "FP",
    ]
    assert text.splitlines()[1].endswith("*") and "Near/hanim_l_wrist" in text
    # with the rd weights, their logs, corrected as FP is; a weight of 0 has none
    rows, _ = priority_table(places, rules, {1: 0.5, 2: 2.0, 3: 0.0})
    assert rows[0].rd == pytest.approx(math.log(0.5) + 4) and rows[1].rd == pytest.approx(
        math.log(2)
    )
    assert rows[2].rd is None and rows[2].as_dict()["rd"] is None
    lines = format_priority_table(rows).splitlines()
    assert lines[0].split()[-1] == "rd" and lines[1].endswith("3.31*") and lines[3].endswith(" -")


WALKERS = """#VRML V2.0 utf8
PROTO Walker [ ] {
  DEF Body Transform { children Shape { geometry Box { } } }
  DEF Clock TimeSensor { loop TRUE cycleInterval 2 }
  DEF Move PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 0 1 0 ] }
  ROUTE Clock.fraction_changed TO Move.set_fraction
  ROUTE Move.value_changed TO Body.set_translation
}
Viewpoint { position 0 0 0 }
DEF Body Transform { translation 0 0 -100 }
Transform { translation 0 0 -20 children Walker { } }
Transform { translation 3 0 -4 children Walker { } }
"""


def test_a_channel_in_a_proto_body_ranks_at_its_nearest_instance():
    """Every instance plays the body's one channel; its errors show most at the nearest
    (5 m here), not at 1 m, nor at a DEF of the same name outside the PROTO (100 m)."""
    scene = vrmltools.parse(WALKERS)
    (channel,) = extract(scene).channels
    ranks = scene_priorities(scene, [channel], np.array([0.0, 1.0, 2.0]))
    assert channel.scope == "Walker"
    np.testing.assert_allclose(ranks.distances[:, 0], [5.0, 5.0])


def test_a_priorities_file_that_is_not_utf8_is_located_by_line_and_column(tmp_path):
    path = tmp_path / "p.txt"
    path.write_bytes("*pinky* -1\nca\u00e9\n".encode("cp1252"))
    with pytest.raises(VrmlError) as error:
        read_priority_rules(str(path))
    assert str(error.value.location) == f"{path}:2:3" and error.value.first.code == "S150"


def test_a_priorities_file_far_too_large_is_refused_before_it_is_read(tmp_path):
    """Found by a fuzz run: ``--priorities /dev/zero`` filled 2 GiB of memory first."""
    path = tmp_path / "p.txt"
    with open(path, "wb") as handle:
        handle.truncate(MAX_RULES_BYTES + 1)  # sparse: no disk used
    with pytest.raises(VrmlError) as error:
        read_priority_rules(str(path))
    assert error.value.first.code == "V103" and str(error.value.location) == str(path)
