"""Euler conventions, quaternions and SFRotation, FK, and the H-Anim mapping of the clips.

The round trip meant here is geometric: FK of the mapped H-Anim skeleton (centres and
rotations, VRML Transform semantics) gives the same world joint positions as FK of the BVH.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vrmltools.errors import BvhError
from vrmltools.mocap import kinematics as kin
from vrmltools.mocap.bvh import Bvh, parse_bvh, read_bvh
from vrmltools.mocap.skeletons import (
    detect_family,
    hanim_forward_kinematics,
    hanim_parents,
    is_hanim_ancestor,
    load_families,
    load_mapping,
    map_to_hanim,
    trim_lead_in,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MOCAP = SHARED / "mocap"
needs_clips = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
CLIPS = ["01_03", "131_02", "14_08", "02_01", "02_03", "02_04", "03_01"]
FAMILY = {"01_03": "cmu_motionbuilder", "131_02": "cmu_3dsmax"} | {
    c: "cmu_daz" for c in ["14_08", "02_01", "02_03", "02_04", "03_01"]
}
# Highest point (joint or End Site) above the floor (y = 0) at frame 0, metres: the CMU head
# End Site, the Daz eyes (the Daz head has no End Site).  Measured; see test_figure_heights.
TOP_AT_FRAME_0 = {
    "01_03": 1.533,
    "131_02": 1.462,
    "14_08": 1.538,
    "02_01": 1.549,
    "02_03": 1.549,
    "02_04": 1.549,
    "03_01": 1.551,
}


def clip(name: str) -> Bvh:
    return read_bvh(MOCAP / f"{name}.bvh")


def unit(name: str) -> float:
    return load_families()[FAMILY[name]].unit_m


# --- Euler angles: hand examples -----------------------------------------------------------


def test_axis_matrices_are_right_handed_and_active() -> None:
    x, y, z = np.eye(3)
    np.testing.assert_allclose(kin.axis_matrices("Z", 90.0) @ x, y, atol=1e-15)
    np.testing.assert_allclose(kin.axis_matrices("X", 90.0) @ y, z, atol=1e-15)
    np.testing.assert_allclose(kin.axis_matrices("Y", 90.0) @ z, x, atol=1e-15)


def test_channel_order_left_to_right_is_r1_r2_r3() -> None:
    """``Zrotation Xrotation`` = Rz @ Rx: a joint vector turns about X first, then Z."""
    y = np.array([0.0, 1.0, 0.0])
    zx = kin.euler_to_matrix(np.array([[90.0, 90.0]]), "ZX")[0]
    xz = kin.euler_to_matrix(np.array([[90.0, 90.0]]), "XZ")[0]
    np.testing.assert_allclose(zx @ y, [0, 0, 1], atol=1e-15)  # Rx: y -> z; Rz keeps z
    np.testing.assert_allclose(xz @ y, [-1, 0, 0], atol=1e-15)  # Rz: y -> -x; Rx keeps -x


def test_three_angle_example_by_hand() -> None:
    c, s = math.cos, math.sin
    a, b, g = map(math.radians, (30.0, 45.0, 60.0))
    rz = np.array([[c(a), -s(a), 0], [s(a), c(a), 0], [0, 0, 1]])
    ry = np.array([[c(b), 0, s(b)], [0, 1, 0], [-s(b), 0, c(b)]])
    rx = np.array([[1, 0, 0], [0, c(g), -s(g)], [0, s(g), c(g)]])
    got = kin.euler_to_matrix(np.array([30.0, 45.0, 60.0]), "ZYX")
    np.testing.assert_allclose(got, rz @ ry @ rx, atol=1e-15)
    np.testing.assert_allclose(got[2, 0], -math.sin(b), atol=1e-15)  # -sin(Y) for ZYX


TWO_JOINTS = """HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT B
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0 0 0 0
10 0 0 90 0 90 0 -90 0
"""


def test_forward_kinematics_hand_example() -> None:
    """Frame 1: the root at x=10 turns by Rz(90) @ Rx(90), which takes B's offset (0 1 0) to
    (0 0 1).  B turns by Rx(-90): its End Site (0 2 0) becomes (0 0 -2) in the root frame,
    then Rx(90) gives (0 2 0) and Rz(90) gives (-2 0 0): world (8 0 1)."""
    pose = kin.forward_kinematics(parse_bvh(TWO_JOINTS))
    np.testing.assert_allclose(pose.positions[0], [[0, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(pose.end_sites[0, 1], [0, 3, 0], atol=1e-15)
    assert np.isnan(pose.end_sites[:, 0]).all()
    np.testing.assert_allclose(pose.positions[1], [[10, 0, 0], [10, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(pose.end_sites[1, 1], [8, 0, 1], atol=1e-15)
    np.testing.assert_allclose(kin.rest_positions(parse_bvh(TWO_JOINTS)), [[0, 0, 0], [0, 1, 0]])


@needs_clips
def test_convention_keeps_the_climber_upright(monkeypatch: pytest.MonkeyPatch) -> None:
    """On real data: with R1 R2 R3 the 01_03 performer stands (root-to-head tilt ~22 deg,
    median); with the reverse product R3 R2 R1 he lies flat (~89 deg)."""

    def tilt() -> float:
        bvh = trim_lead_in(clip("01_03"))
        pose = kin.forward_kinematics(bvh)
        up = pose.positions[:, bvh.index("Head")] - pose.positions[:, 0]
        return float(np.degrees(np.median(np.arccos(up[:, 1] / np.linalg.norm(up, axis=1)))))

    assert tilt() < 30
    forward = kin.euler_to_matrix
    monkeypatch.setattr(kin, "euler_to_matrix", lambda d, order: forward(d[..., ::-1], order[::-1]))
    assert tilt() > 80


# --- quaternions and SFRotation ------------------------------------------------------------

angles = st.floats(-720, 720, allow_nan=False)
orders = st.sampled_from(["ZYX", "ZXY", "XYZ", "XZY", "YXZ", "YZX", "ZX", "Y"])
unit_axes = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@given(st.lists(angles, min_size=3, max_size=3), orders)
def test_euler_quaternion_matches_matrix(values: list[float], order: str) -> None:
    degrees = np.array([values[: len(order)]])
    q = kin.euler_to_quaternion(degrees, order)
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        kin.quaternion_to_matrix(q), kin.euler_to_matrix(degrees, order), atol=1e-12
    )


@given(unit_axes, st.floats(0, math.pi, allow_nan=False))
def test_axis_angle_round_trip(axis: tuple[float, float, float], angle: float) -> None:
    given_rotation = np.array([*axis, angle])
    q = kin.axis_angle_to_quaternion(given_rotation)
    back = kin.quaternion_to_axis_angle(q)
    np.testing.assert_allclose(np.linalg.norm(back[:3]), 1.0, atol=1e-12)
    assert 0 <= back[3] <= math.pi
    # the same rotation, whatever the axis sign or the axis chosen for a ~zero angle
    np.testing.assert_allclose(
        kin.quaternion_to_matrix(kin.axis_angle_to_quaternion(back)),
        kin.quaternion_to_matrix(q),
        atol=1e-9,
    )
    if 1e-6 < angle < math.pi - 1e-6:
        np.testing.assert_allclose(
            back, [*(np.array(axis) / np.linalg.norm(axis)), angle], atol=1e-7
        )


@given(
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)
)
def test_quaternion_round_trip_up_to_sign(raw: tuple[float, float, float, float]) -> None:
    q = kin.quaternion_normalize(np.array(raw))
    again = kin.axis_angle_to_quaternion(kin.quaternion_to_axis_angle(q))
    assert min(np.abs(again - q).max(), np.abs(again + q).max()) < 1e-9


def test_zero_angle_has_the_default_axis() -> None:
    tiny = kin.axis_angle_to_quaternion(np.array([[0.3, -0.5, 0.8, 1e-14], [1, 0, 0, 0]]))
    np.testing.assert_array_equal(kin.quaternion_to_axis_angle(tiny), [[0, 0, 1, 0]] * 2)
    np.testing.assert_array_equal(
        kin.quaternion_to_axis_angle(-kin.IDENTITY_QUATERNION), [0, 0, 1, 0]
    )
    half_turn = kin.quaternion_to_axis_angle(np.array([0.0, 0.0, -1.0, 0.0]))
    np.testing.assert_allclose(half_turn, [0, 1, 0, math.pi])  # sign chosen, angle in [0, pi]
    with pytest.raises(ValueError):
        kin.axis_angle_to_quaternion(np.array([0, 0, 0, 1.0]))


def test_quaternion_continuity() -> None:
    q = kin.euler_to_quaternion(np.array([[170.0], [179.0], [-179.0], [-170.0]]), "Y")
    assert q[2] @ q[1] < 0  # the sign jump at 180 deg
    smooth = kin.quaternion_continuous(q)
    assert (np.einsum("ij,ij->i", smooth[1:], smooth[:-1]) > 0.9).all()
    np.testing.assert_allclose(np.abs(smooth), np.abs(q))


# --- the clips: families, units, lead-in, facing -------------------------------------------


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_detect_family(name: str) -> None:
    assert detect_family(clip(name)) == FAMILY[name]


def test_detect_family_rejects_a_foreign_skeleton() -> None:
    with pytest.raises(BvhError, match="skeleton not recognised"):
        detect_family(parse_bvh(TWO_JOINTS))


def test_unit_is_the_cmu_faq_factor() -> None:
    families = load_families()
    assert families["cmu_motionbuilder"].unit_m == (1.0 / 0.45) * 2.54 / 100.0
    assert families["cmu_3dsmax"].unit_m == families["cmu_motionbuilder"].unit_m
    assert families["cmu_daz"].unit_m == 0.01
    assert {f.facing for f in families.values()} == {"+Z"}


@needs_clips
@pytest.mark.parametrize(
    ("name", "thigh", "shin"),
    [
        ("01_03", "LeftLeg", "LeftFoot"),
        ("131_02", "LeftKnee", "LeftAnkle"),
        ("02_01", "lShin", "lFoot"),
    ],
)
def test_leg_length_in_metres(name: str, thigh: str, shin: str) -> None:
    """MANIFEST leg_len_units (thigh + shin) times the unit: 0.83, 0.80, 0.82 m."""
    bvh = clip(name)
    length = sum(np.linalg.norm(bvh.joints[bvh.index(j)].offset) for j in (thigh, shin))
    expected = {"01_03": 14.649, "131_02": 14.213, "02_01": 82.233}[name]
    assert length == pytest.approx(expected, abs=1e-3)
    assert 0.78 < length * unit(name) < 0.86


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_figure_heights(name: str) -> None:
    """Highest joint or End Site above the floor at frame 0, and the floor is y = 0 (+Y up)."""
    bvh = clip(name)
    pose = kin.forward_kinematics(bvh)
    points = np.concatenate([pose.positions, pose.end_sites], axis=1) * unit(name)
    top = np.nanmax(points[0, :, 1])
    assert top == pytest.approx(TOP_AT_FRAME_0[name], abs=0.002)
    assert 1.40 < top < 1.60
    lowest = np.nanmin(points[:, :, 1], axis=1)
    if name != "03_01":  # uneven terrain: steps down to -0.26 m
        assert -0.01 < np.percentile(lowest, 5) < 0.07
    head = bvh.index("Head" if "Head" in bvh.names else "head")
    assert (pose.positions[:, head, 1] > pose.positions[:, 0, 1]).mean() > 0.95


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_rest_pose_faces_plus_z_with_left_at_plus_x(name: str) -> None:
    bvh = clip(name)
    rest, ends = kin.rest_positions(bvh), kin.rest_end_sites(bvh)
    pairs = [
        (bvh.index(name), bvh.index(right + name[len(left) :]))
        for name in bvh.names
        for left, right in (("Left", "Right"), ("left", "right"), ("L", "R"), ("l", "r"))
        if name.startswith(left) and right + name[len(left) :] in bvh.names
    ]
    assert len(pairs) >= 12
    dx = np.array([rest[left, 0] - rest[right, 0] for left, right in pairs])
    assert (dx >= -1e-12).all() and (dx > 0).mean() > 0.8  # every Left joint at +X
    feet = [i for i, j in enumerate(bvh.joints) if j.name in {"LeftToeBase", "LeftToe", "lFoot"}]
    assert ends[feet[0], 2] - rest[feet[0], 2] > 0.5 * np.abs(ends[feet[0]] - rest[feet[0]]).max()
    top = np.nanargmax(ends[:, 1])
    assert ends[top, 1] > rest[0, 1]  # head above hips: +Y up


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_lead_in_frames(name: str) -> None:
    """Dropped frames jump (root-relative joint motion > 3x the clip's median step); the first
    kept step does not.  MotionBuilder frame 0 holds integer angles (the T-pose)."""
    bvh = clip(name)
    lead = load_families()[FAMILY[name]].lead_in_frames
    pose = kin.forward_kinematics(bvh, slice(0, 200))
    local = pose.positions - pose.positions[:, :1]
    step = np.linalg.norm(np.diff(local, axis=0), axis=2).max(axis=1)
    median = np.median(step)
    assert (step[:lead] > 3 * median).all()
    assert step[lead] < 3 * median
    assert trim_lead_in(bvh).n_frames == bvh.n_frames - lead
    if lead == 1:
        assert np.array_equal(bvh.frames[0, 3:], np.round(bvh.frames[0, 3:]))


# --- H-Anim mapping ------------------------------------------------------------------------


def test_joint_table_is_the_shared_spec() -> None:
    spec = SHARED / "spec" / "hanim-1.1-joints.tsv"
    if not spec.is_file():
        pytest.skip("../shared/spec not present")
    with spec.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    assert hanim_parents() == {r["joint_name"]: r["parent_joint"].strip("-") for r in rows}
    assert len(rows) == 94


def test_mapping_table_names_are_hanim_and_rules_are_stated() -> None:
    tree = hanim_parents()
    for family in load_families():
        table = load_mapping(family)
        for bvh_joint, target in table.items():
            assert target == "" or target in tree or target == bvh_joint
        assert list(table.values()).count("HumanoidRoot") == 1
    path = Path(kin.__file__).with_name("hanim_map.tsv")
    with path.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    for row in rows:
        if not row["hanim_joint"]:
            assert row["note"].startswith(("merge into parent", "keep own name"))


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_mapped_parents_are_hanim_ancestors(name: str) -> None:
    skeleton = map_to_hanim(clip(name))
    tree = hanim_parents()
    assert skeleton.names[0] == "HumanoidRoot" and skeleton.kept == ()
    for joint in skeleton.joints[1:]:
        assert is_hanim_ancestor(skeleton.names[joint.parent], joint.name, tree)
    expected = {"cmu_motionbuilder": 29, "cmu_3dsmax": 29, "cmu_daz": 41}[FAMILY[name]]
    assert len(skeleton.joints) == expected  # the hip / buttock joints merged
    assert skeleton.joints[skeleton.index("l_hip")].center[0] > 0  # left at +X


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_hanim_fk_equals_bvh_fk(name: str) -> None:
    bvh = trim_lead_in(clip(name)).slice_frames(0, 300)
    frames = min(300, clip(name).n_frames - load_families()[FAMILY[name]].lead_in_frames)
    skeleton = map_to_hanim(bvh)
    positions, sites = hanim_forward_kinematics(skeleton)
    pose = kin.forward_kinematics(bvh)
    expected = pose.positions[:, [j.source for j in skeleton.joints]] * unit(name)
    owners = [s for j in skeleton.joints for s in j.end_site_sources]
    assert positions.shape == (frames, len(skeleton.joints), 3)
    assert np.abs(positions - expected).max() < 1e-6
    assert np.abs(sites - pose.end_sites[:, owners] * unit(name)).max() < 1e-6
    # the rest pose stands on y = 0 and HumanoidRoot moves by translation only
    centers = np.array([j.center for j in skeleton.joints])
    assert np.min(centers[:, 1]) >= 0 and skeleton.translation.shape == (frames, 3)
    np.testing.assert_allclose(np.linalg.norm(skeleton.rotations, axis=-1), 1.0, atol=1e-12)


@needs_clips
def test_merging_a_moving_joint() -> None:
    """Merging LeftHand is exact (its kept children sit on its centre), so it goes; LowerBack
    rotates Spine's offset, so it is kept under its own name.  FK stays equal either way."""
    bvh = trim_lead_in(clip("01_03")).slice_frames(0, 200)
    table = load_mapping("cmu_motionbuilder") | {"LeftHand": "", "LowerBack": ""}
    skeleton = map_to_hanim(bvh, mapping=table)
    assert "l_wrist" not in skeleton.names and skeleton.kept == ("LowerBack",)
    thumb = skeleton.joints[skeleton.index("l_thumb1")]
    assert skeleton.names[thumb.parent] == "l_elbow"
    assert thumb.merged == (bvh.index("LeftHand"),)
    positions, _ = hanim_forward_kinematics(skeleton)
    expected = kin.forward_kinematics(bvh).positions[:, [j.source for j in skeleton.joints]]
    assert np.abs(positions - expected * unit("01_03")).max() < 1e-6


THREE_JOINTS = (
    TWO_JOINTS.replace(
        "    End Site\n    {\n      OFFSET 0 2 0\n    }\n",
        "    JOINT C\n    {\n      OFFSET 0 2 0\n      CHANNELS 3 Zrotation Xrotation"
        " Yrotation\n    }\n",
    )
    .replace("0 0 0 0 0 0 0 0 0\n", "0 0 0 0 0 0 0 0 0 0 0 0\n")
    .replace("0 -90 0\n", "0 -90 0 0 0 0\n")
)


def test_mapping_rejects_a_wrong_hierarchy() -> None:
    bvh = parse_bvh(THREE_JOINTS)
    assert bvh.names == ("A", "B", "C") and bvh.n_channels == 12
    with pytest.raises(ValueError, match="'C' -> 'l_hip' sits below 'l_knee'"):
        map_to_hanim(
            bvh, family="cmu_daz", mapping={"A": "HumanoidRoot", "B": "l_knee", "C": "l_hip"}
        )
    map_to_hanim(bvh, family="cmu_daz", mapping={"A": "HumanoidRoot", "B": "l_hip", "C": "l_knee"})
    with pytest.raises(ValueError, match=r"not an H-Anim 1\.1 joint"):
        map_to_hanim(
            parse_bvh(TWO_JOINTS), family="cmu_daz", mapping={"A": "HumanoidRoot", "B": "l_kneee"}
        )


def test_sfrotations_of_the_mapping() -> None:
    skeleton = map_to_hanim(
        parse_bvh(TWO_JOINTS), family="cmu_daz", mapping={"A": "HumanoidRoot", "B": "vl5"}
    )
    rotations = skeleton.sfrotations()
    np.testing.assert_allclose(rotations[0], [[0, 0, 1, 0]] * 2)
    np.testing.assert_allclose(rotations[1, 1], [-1, 0, 0, math.pi / 2])  # B: Xrotation -90
    np.testing.assert_allclose(skeleton.translation[1] - skeleton.translation[0], [0.1, 0, 0])
