"""The H-Anim 1.1 humanoid writer: PROTO interfaces as the spec tables say, the Joint tree,
the joints/segments/sites lists, one interpolator per moving joint, and bone geometry."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vrmltools
from vrmltools.mocap import kinematics as kin
from vrmltools.mocap.bvh import parse_bvh
from vrmltools.mocap.humanoid import (
    Figure,
    _rotation_from_y,
    channel_count,
    frame_keys,
    hanim_protos,
    humanoid_scene,
)
from vrmltools.mocap.skeletons import map_to_hanim
from vrmltools.syntax.reader import read_value

SPEC = Path(__file__).resolve().parents[1].parent / "shared" / "spec" / "hanim-1.1.md"

# A hip, a moving knee and a still ankle; Frame Time 0.1 s, three frames.
LEG = """HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -40 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -5 12
        }
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 90 0 0 0 0 0 0 0 0 0 0 0 10 0
1 90 0 0 5 0 0 20 0 0 30 0 0 10 0
2 90 0 0 10 0 0 40 0 0 60 0 0 10 0
"""
MAPPING = {"Hips": "HumanoidRoot", "LeftUpLeg": "l_hip", "LeftLeg": "l_knee", "LeftFoot": "l_ankle"}


def leg() -> vrmltools.Scene:
    skeleton = map_to_hanim(parse_bvh(LEG), mapping=MAPPING, unit=0.01)
    return vrmltools.parse(vrmltools.dump(humanoid_scene(Figure(skeleton, name="leg"))))


def spec_interface(node: str) -> list[tuple[str, str, str, str]]:
    """The ``| kind | type | name | default |`` rows of the spec sheet's table for ``node``."""
    text = SPEC.read_text(encoding="utf-8")
    section = re.search(rf"^### {node}\b.*?(?=^### |^## )", text, re.S | re.M)
    assert section is not None
    rows = re.findall(
        r"^\| (field|exposedField|eventIn) \| (\w+) \| (\w+) \|\s*(.*?)\s*\|$",
        section.group(0),
        re.M,
    )
    return rows


@pytest.mark.skipif(not SPEC.is_file(), reason="../shared/spec not present")
@pytest.mark.parametrize("name", ["Humanoid", "Joint", "Segment", "Site"])
def test_proto_interfaces_are_the_spec_tables(name: str) -> None:
    proto = next(p for p in hanim_protos() if p.name == name)
    rows = spec_interface(name)
    assert sorted((d.access, d.type, d.name) for d in proto.interface) == sorted(
        r[:3] for r in rows
    )
    for access, ftype, field, default in rows:
        if access == "eventIn":
            continue
        decl = next(d for d in proto.interface if d.name == field)
        text = {"[]": "[ ]"}.get(default, default)
        assert _plain(decl.value) == _plain(read_value(text, ftype)), field


def _plain(value: object) -> object:
    return np.asarray(value).tolist() if isinstance(value, (np.ndarray, tuple)) else value


def test_joint_tree_lists_and_names() -> None:
    scene = leg()
    assert not scene.diagnostics
    humanoid = scene.defs["hanim_humanoid"]
    assert humanoid["version"] == "1.1" and humanoid["name"] == "leg"
    root = humanoid["humanoidBody"][0]
    assert root.name == "hanim_HumanoidRoot" and root["name"] == "HumanoidRoot"
    names = [j["name"] for j in humanoid["joints"]]
    assert names == ["HumanoidRoot", "l_hip", "l_knee", "l_ankle"]
    assert all(j.name == "hanim_" + j["name"] for j in humanoid["joints"])
    assert [s["name"] for s in humanoid["segments"]] == [
        "sacrum",
        "l_thigh",
        "l_calf",
        "l_hindfoot",
    ]
    assert [s["name"] for s in humanoid["sites"]] == ["l_forefoot_tip"]  # the chain ends here
    knee = scene.defs["hanim_l_knee"]
    assert knee["children"][0].type == "Segment"  # the segment first, then the child joints
    assert [c["name"] for c in knee["children"][1:]] == ["l_ankle"]
    np.testing.assert_allclose(knee["center"], (0.1, 0.45, 0.0))  # rest pose, on the floor
    np.testing.assert_allclose(humanoid["sites"][0]["translation"], (0.1, 0.0, 0.12))


def test_one_interpolator_per_moving_joint() -> None:
    """The root (5 deg a frame about Y), hip and knee move; the ankle keeps 10 deg about X
    as a plain rotation."""
    scene = leg()
    routes = {(r.target, r.target_field): r.source_node for r in scene.routes}
    assert set(routes) >= {
        ("hanim_HumanoidRoot", "set_translation"),
        ("hanim_l_hip", "set_rotation"),
        ("hanim_l_knee", "set_rotation"),
    }
    assert ("hanim_l_ankle", "set_rotation") not in routes
    np.testing.assert_allclose(
        scene.defs["hanim_l_ankle"]["rotation"], (1, 0, 0, np.radians(10)), atol=1e-6
    )
    knee = routes[("hanim_l_knee", "set_rotation")]
    np.testing.assert_allclose(knee["key"], [0, 0.5, 1])
    np.testing.assert_allclose(knee["keyValue"][2], (1, 0, 0, np.radians(60)), atol=1e-6)
    root = routes[("hanim_HumanoidRoot", "set_translation")]
    np.testing.assert_allclose(root["keyValue"][:, 0], [0, 0.01, 0.02])
    clock = scene.defs["anim_clock"]
    assert clock["loop"] is True and clock["cycleInterval"] == pytest.approx(0.2)
    assert all(r.source == "anim_clock" for r in scene.routes if r.target_field == "set_fraction")
    assert sum(r.target_field == "set_fraction" for r in scene.routes) == 4


def test_animate_a_chosen_subset_with_a_tag() -> None:
    skeleton = map_to_hanim(parse_bvh(LEG), mapping=MAPPING, unit=0.01)
    figure = Figure(skeleton, tag="b_", animate=["l_knee", "l_ankle"])
    assert channel_count(figure) == 3
    scene = vrmltools.parse(vrmltools.dump(humanoid_scene(figure)))
    assert {r.target for r in scene.routes if r.target_field == "set_rotation"} == {
        "b_hanim_l_knee",
        "b_hanim_l_ankle",
    }
    assert "b_hanim_l_hip" in scene.defs and "b_anim_clock" in scene.defs
    with pytest.raises(ValueError, match="no such joints"):
        channel_count(Figure(skeleton, animate=["l_elbow"]))


def test_bones_are_cylinders_from_joint_to_child() -> None:
    scene = leg()
    thigh = scene.defs["hanim_l_thigh"]
    (bone,) = [c for c in thigh["children"] if c.type == "Transform"]
    np.testing.assert_allclose(bone["translation"], (0.1, 0.675, 0))
    cylinder = bone["children"][0]["geometry"]
    assert cylinder.type == "Cylinder" and cylinder["height"] == pytest.approx(0.45)
    assert bone["rotation"][3] == pytest.approx(np.pi)  # +Y turned to point down


@given(
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3)
)
def test_rotation_from_y_points_y_along_the_bone(v: tuple[float, float, float]) -> None:
    direction = np.array(v) / np.linalg.norm(v)
    rotation = np.array(_rotation_from_y(direction, 12))
    turned = kin.quaternion_rotate(
        kin.axis_angle_to_quaternion(rotation), np.array([0.0, 1.0, 0.0])
    )
    np.testing.assert_allclose(turned, direction, atol=1e-9)


@given(st.integers(1, 100_000))
def test_frame_keys_run_from_0_to_1_increasing(n: int) -> None:
    keys = frame_keys(n)
    assert keys.shape == (n,) and keys[0] == 0 and keys[-1] == (1 if n > 1 else 0)
    assert (np.diff(keys) > 0).all()


def test_written_text_is_canonical() -> None:
    """What the builder writes is what ``vrmltools fmt`` would write (a fixed point)."""
    skeleton = map_to_hanim(parse_bvh(LEG), mapping=MAPPING, unit=0.01)
    text = vrmltools.dump(humanoid_scene(Figure(skeleton)))
    assert vrmltools.dump(vrmltools.parse(text)) == text
