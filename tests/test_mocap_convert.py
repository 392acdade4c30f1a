"""``vrmltools bvh``: every shared clip converts, reads back cleanly (our reader and
tovrmlx3d), and the written figure moves as the BVH does.

The geometric check: forward kinematics over the Joint tree *as read back from the file*
(each Joint a VRML Transform: ``x -> T + C + R (x - C)``, ISO/IEC 14772-1 6.52, inside the
Humanoid's own translation) against FK computed from the BVH channels directly
(``kinematics.forward_kinematics``, times the unit; the BVH's floor is kept at y = 0, and only
the horizontal start is moved to the origin).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from oracle import TOVRMLX3D, tovrmlx3d_summary

import vrmltools
from vrmltools.cli import main
from vrmltools.mocap import kinematics as kin
from vrmltools.mocap.bvh import read_bvh
from vrmltools.mocap.convert import PLAUSIBLE_HEIGHT_M, Options, convert_bvh, read_mapping
from vrmltools.mocap.resample import decimation_step, resample
from vrmltools.mocap.skeletons import load_families, load_mapping, map_to_hanim
from vrmltools.model.scene import Node, Scene

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
needs_clips = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
# Every clip in the folder (the seven of MANIFEST.tsv, and any added later).
CLIPS = sorted(p.stem for p in MOCAP.glob("*.bvh")) or ["01_03"]
MANIFEST_CLIPS = {"01_03", "131_02", "14_08", "02_01", "02_03", "02_04", "03_01"}
FK_TOLERANCE_M = 2e-5  # 6-decimal rounding of centres and SFRotations: ~5 micrometres seen


@pytest.fixture(scope="module")
def converted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("bvh")
    files = {}
    for name in CLIPS if MOCAP.is_dir() else []:
        files[name] = out / f"{name}.wrl"
        fps = exact_fps(read_bvh(MOCAP / f"{name}.bvh").frame_time)
        source = str(MOCAP / f"{name}.bvh")
        assert main(["bvh", source, "-o", str(files[name]), "--fps", repr(fps)]) == 0
    return files


def exact_fps(frame_time: float) -> float:
    """30 fps where the clip's rate is a multiple of 30 (the CMU clips: 120), else the
    nearest rate that decimates exactly, so FK can be compared frame for frame."""
    if decimation_step(frame_time, 30) is not None:
        return 30.0
    return 1 / frame_time / max(1, round(1 / frame_time / 30))


# --- FK over the written file ---------------------------------------------------------------


def _joint_children(node: Node) -> list[Node]:
    return [c for c in node["children"] if c.type == "Joint"]


def _routed(scene: Scene) -> dict[tuple[str, str], Node]:
    """(target DEF, eventIn) -> the interpolator routed to it."""
    return {
        (r.target, r.target_field): r.source_node
        for r in scene.routes
        if r.source_node is not None and r.source_node.type.endswith("Interpolator")
    }


def _values(node: Node, field: str, routed: dict[tuple[str, str], Node], n: int) -> np.ndarray:
    interpolator = routed.get((node.name or "", "set_" + field))
    if interpolator is not None:
        return np.asarray(interpolator["keyValue"], dtype=float)
    return np.broadcast_to(
        np.asarray(node[field], dtype=float), (n, 3 if field != "rotation" else 4)
    )


def written_fk(
    scene: Scene, n: int, humanoid: Node | None = None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """World positions (n, 3) of every Joint centre and Site of a Humanoid (default: the
    first), by name, from the file."""
    humanoid = humanoid or next(node for node in scene if node.type == "Humanoid")
    routed = _routed(scene)
    joints: dict[str, np.ndarray] = {}
    sites: dict[str, np.ndarray] = {}
    start = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    start[:, :3, 3] = humanoid["translation"]

    def visit(joint: Node, parent: np.ndarray) -> None:
        center = np.asarray(joint["center"], dtype=float)
        translation = _values(joint, "translation", routed, n)
        rotation = kin.quaternion_to_matrix(
            kin.axis_angle_to_quaternion(_values(joint, "rotation", routed, n))
        )
        local = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        local[:, :3, :3] = rotation
        local[:, :3, 3] = translation + center - rotation @ center
        world = parent @ local
        joints[joint["name"]] = world[:, :3, :3] @ center + world[:, :3, 3]
        segment = next(c for c in joint["children"] if c.type == "Segment")
        for site in (c for c in segment["children"] if c.type == "Site"):
            sites[site["name"]] = (
                world[:, :3, :3] @ np.asarray(site["translation"]) + world[:, :3, 3]
            )
        for child in _joint_children(joint):
            visit(child, world)

    visit(humanoid["humanoidBody"][0], start)
    return joints, sites


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_written_figure_moves_as_the_bvh(name: str, converted: dict[str, Path]) -> None:
    scene = vrmltools.load(converted[name])
    assert not [d for d in scene.diagnostics if d.is_error]
    bvh = read_bvh(MOCAP / f"{name}.bvh")
    result = convert_bvh(bvh, Options(fps=exact_fps(bvh.frame_time)))
    clip = bvh.slice_frames(result.lead_in)
    step = decimation_step(bvh.frame_time, exact_fps(bvh.frame_time))
    assert step is not None and (step == 4 or name not in MANIFEST_CLIPS)  # 120 -> 30 fps
    pose = kin.forward_kinematics(clip, slice(None, None, step))
    unit = load_families()[result.skeleton.family].unit_m
    shift = np.array(result.figure.placement)  # the BVH floor stays y = 0
    joints, sites = written_fk(scene, pose.positions.shape[0])
    errors = []
    for hj in result.skeleton.joints:
        errors.append(np.abs(joints[hj.name] - (pose.positions[:, hj.source] * unit + shift)))
    site_ends = [s for hj in result.skeleton.joints for s in hj.end_site_sources]
    assert len(sites) == len(site_ends) > 0
    for site, source in zip(sites.values(), site_ends, strict=True):
        errors.append(np.abs(site - (pose.end_sites[:, source] * unit + shift)))
    worst = max(float(e.max()) for e in errors)
    print(f"{name}: {pose.positions.shape[0]} frames, max FK error {worst * 1000:.4f} mm")
    assert worst < FK_TOLERANCE_M


@needs_clips
@pytest.mark.parametrize("name", CLIPS)
def test_figure_stands_in_metres_facing_plus_z(name: str, converted: dict[str, Path]) -> None:
    """Rest pose on the floor, +Y up, the left hip at +X, the toes towards +Z, 1.3-1.6 m to
    the highest End Site (see ``convert`` on why that is not the stature), first root
    position above the origin."""
    scene = vrmltools.load(converted[name])
    centers = {n["name"]: np.array(n["center"]) for n in scene if n.type == "Joint"}
    sites = {n["name"]: np.array(n["translation"]) for n in scene if n.type == "Site"}
    assert centers["l_hip"][0] > 0.05 > -0.05 > centers["r_hip"][0]
    assert centers["skullbase"][1] > centers["HumanoidRoot"][1] > centers["l_knee"][1]
    toe = sites["l_forefoot_tip"]  # the End Site of the toe, or of the foot (cmu_daz)
    assert toe[2] > centers["l_ankle"][2]
    points = np.vstack([*centers.values(), *sites.values()])
    assert points[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert PLAUSIBLE_HEIGHT_M[0] < points[:, 1].max() < PLAUSIBLE_HEIGHT_M[1]
    if name in MANIFEST_CLIPS:
        assert 1.35 < points[:, 1].max() < 1.55
    humanoid = next(n for n in scene if n.type == "Humanoid")
    root = next(n for n in scene if n.type == "PositionInterpolator")["keyValue"][0]
    start = np.asarray(humanoid["translation"]) + root + centers["HumanoidRoot"]
    assert start[[0, 2]] == pytest.approx([0.0, 0.0], abs=1e-5)


@needs_clips
@pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d not installed")
@pytest.mark.parametrize("name", CLIPS)
def test_tovrmlx3d_reads_the_humanoid(name: str, converted: dict[str, Path]) -> None:
    summary = tovrmlx3d_summary(converted[name])
    scene = vrmltools.load(converted[name])
    assert summary.warnings == ()
    assert summary.route_count == len(scene.routes)
    assert summary.proto_names == {"Humanoid", "Joint", "Segment", "Site"}
    assert summary.node_counts["Joint"] == 2 * sum(
        n.type == "Joint" for n in scene.walk(unique=True)
    )


# --- options --------------------------------------------------------------------------------


@needs_clips
def test_frame_rates_and_lead_in() -> None:
    bvh = read_bvh(MOCAP / "02_03.bvh")  # 174 frames at 120 fps, 5 lead-in frames
    assert convert_bvh(bvh).skeleton.n_frames == len(range(5, 174, 4))
    kept = convert_bvh(bvh, Options(keep_lead_in=True))
    assert kept.lead_in == 0 and kept.skeleton.n_frames == len(range(0, 174, 4))
    at_40 = convert_bvh(bvh, Options(fps=40)).skeleton
    full = map_to_hanim(bvh.slice_frames(5))
    np.testing.assert_array_equal(at_40.rotations, full.rotations[::3])
    at_25 = convert_bvh(bvh, Options(fps=25)).skeleton  # 120/25 is not whole: slerp
    # 169 frames of 1/120.0005 s (Frame Time .0083333) last 1.39999 s: 35 samples of 1/25 s
    assert at_25.n_frames == 35 and at_25.frame_time == 1 / 25
    np.testing.assert_allclose(at_25.rotations[1], resample(full, 25).rotations[1])
    q = at_25.rotations[5]  # t = 0.2 s is source frame 24.0001
    assert np.abs(np.sum(q * full.rotations[24], axis=-1)) == pytest.approx(1.0, abs=1e-6)
    assert np.abs(np.sum(q * full.rotations[25], axis=-1)).min() < 1 - 1e-6


@needs_clips
def test_user_map_and_scale_convert_an_unknown_rig(tmp_path: Path) -> None:
    """A renamed rig is not recognised; with --map and --scale it converts (family custom)."""
    text = (MOCAP / "02_01.bvh").read_text()
    table = load_mapping("cmu_daz")
    renamed = text
    for bvh_name in sorted(table, key=len, reverse=True):
        renamed = renamed.replace(f" {bvh_name}\n", f" X{bvh_name}\n")
    rig = tmp_path / "rig.bvh"
    rig.write_text(renamed)
    out = tmp_path / "rig.wrl"
    assert main(["bvh", str(rig), "-o", str(out)]) == 1
    rows = ["bvh_joint\thanim_joint\tnote"]
    rows += [
        f"X{b}\t{'' if h == b else h}\t{'keep own name' if h == b else ''}"
        for b, h in table.items()
    ]
    mapping = tmp_path / "rig.tsv"
    mapping.write_text("\n".join(rows) + "\n")
    assert read_mapping(str(mapping))["Xhip"] == "HumanoidRoot"
    assert main(["bvh", str(rig), "-o", str(out), "--map", str(mapping), "--scale", "0.01"]) == 0
    assert main(["bvh", str(MOCAP / "02_01.bvh"), "-o", str(tmp_path / "ref.wrl")]) == 0
    ours, ref = vrmltools.load(out), vrmltools.load(tmp_path / "ref.wrl")
    assert [n["center"] for n in ours if n.type == "Joint"] == [
        n["center"] for n in ref if n.type == "Joint"
    ]
    custom = Options(mapping=read_mapping(str(mapping)), scale=0.01)
    assert convert_bvh(read_bvh(rig), custom).skeleton.family == "custom"


@needs_clips
def test_wrong_unit_warns_b104(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "giant.wrl"
    assert main(["bvh", str(MOCAP / "02_01.bvh"), "-o", str(out), "--scale", "0.0254"]) == 0
    err = capsys.readouterr().err
    assert "[B104]" in err and "3.88 m tall" in err and "--scale" in err
    assert convert_bvh(read_bvh(MOCAP / "02_01.bvh")).diagnostics == []


# --- errors: located, no traceback, no output -----------------------------------------------

FOREIGN = """HIERARCHY
ROOT Pelvis
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  End Site
  {
    OFFSET 0 1 0
  }
}
MOTION
Frames: 1
Frame Time: 0.1
0 0 0 0 0 0
"""


# Two CMU joint names, but not a CMU release; and a position channel below the root.
SMALL_RIG = (
    FOREIGN.replace("Pelvis", "Hips")
    .replace(
        "  End Site\n  {\n    OFFSET 0 1 0\n  }\n",
        "  JOINT LeftUpLeg\n  {\n    OFFSET 1 0 0\n    CHANNELS 1 Xposition\n"
        "    End Site\n    {\n      OFFSET 0 -1 0\n    }\n  }\n",
    )
    .replace("0 0 0 0 0 0\n", "0 0 0 0 0 0 0\n")
)
SMALL_MAP = "bvh_joint\thanim_joint\nHips\tHumanoidRoot\nLeftUpLeg\tl_hip\n"


@pytest.mark.parametrize(
    ("bvh", "table", "args", "code", "words"),
    [
        ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n", None, [], "B101", "in.bvh:5:1"),
        (FOREIGN, None, [], "B105", "skeleton not recognised"),
        (
            FOREIGN,
            "bvh_joint\thanim_joint\nPelvis\tsacroiliac\n",
            ["--scale", "1"],
            "B106",
            "must map to HumanoidRoot",
        ),
        (FOREIGN, "joint\thanim\n", ["--scale", "1"], "B106", "rig.tsv:1:1: error"),
        (
            FOREIGN,
            "bvh_joint\thanim_joint\nPelvis\n",
            ["--scale", "1"],
            "B106",
            "rig.tsv:2:1: error",
        ),
        (FOREIGN, "bvh_joint\thanim_joint\nA\tB\nA\tB\n", ["--scale", "1"], "B106", "listed twice"),
        (SMALL_RIG, None, [], "B105", "its 2 joint names match"),
        (SMALL_RIG, SMALL_MAP, ["--scale", "1"], "B106", "position channels on the non-root"),
    ],
)
def test_bad_input_is_a_located_error(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    bvh: str,
    table: str | None,
    args: list[str],
    code: str,
    words: str,
) -> None:
    source = tmp_path / "in.bvh"
    source.write_text(bvh)
    if table is not None:
        (tmp_path / "rig.tsv").write_text(table)
        args = [*args, "--map", str(tmp_path / "rig.tsv")]
    out = tmp_path / "out.wrl"
    assert main(["bvh", str(source), "-o", str(out), *args]) == 1
    err = capsys.readouterr().err
    assert f"[{code}]" in err and words in err and "Traceback" not in err
    assert not out.exists()


@needs_clips
def test_no_frames_left_after_the_lead_in() -> None:
    """A Daz clip cut to 3 frames is all lead-in (5 frames): B107, unless kept."""
    short = read_bvh(MOCAP / "02_01.bvh").slice_frames(0, 3)
    with pytest.raises(vrmltools.VrmlError, match="no motion frames") as caught:
        convert_bvh(short)
    assert caught.value.first.code == "B107"
    assert convert_bvh(short, Options(keep_lead_in=True)).skeleton.n_frames == 1


@pytest.mark.parametrize(
    "args", [["--fps", "0"], ["--fps", "x"], ["--scale", "-1"], ["--scale", "1e300"]]
)
def test_bad_options_are_usage_errors(tmp_path: Path, args: list[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["bvh", str(tmp_path / "in.bvh"), "-o", str(tmp_path / "out.wrl"), *args])
    assert caught.value.code == 2


def test_existing_output_needs_force(tmp_path: Path) -> None:
    source, out = tmp_path / "in.bvh", tmp_path / "out.wrl"
    source.write_text(FOREIGN)
    out.write_text("keep me")
    assert main(["bvh", str(source), "-o", str(out)]) == 2
    assert main(["bvh", str(source), "-o", str(source), "--force"]) == 2
    assert out.read_text() == "keep me"


def test_a_frame_rate_past_what_a_stream_holds_is_a_usage_error(tmp_path: Path, capsys) -> None:
    source, table, out = tmp_path / "in.bvh", tmp_path / "rig.tsv", tmp_path / "out.wrl"
    source.write_text(FOREIGN)
    table.write_text("bvh_joint\thanim_joint\nPelvis\tHumanoidRoot\n")
    rig = ["--map", str(table), "--scale", "1"]
    assert main(["bvh", str(source), "-o", str(out), *rig, "--fps", "1e300"]) == 2
    assert "--fps: 1e+300 frames/s makes" in capsys.readouterr().err and not out.exists()
    assert main(["bvh", str(source), "-o", str(out), *rig]) == 0  # the same clip converts


def test_a_joint_table_saved_with_a_byte_order_mark_reads(tmp_path: Path) -> None:
    table = tmp_path / "map.tsv"
    table.write_bytes(b"\xef\xbb\xbf" + SMALL_MAP.encode())
    assert read_mapping(str(table))["Hips"] == "HumanoidRoot"


def test_a_table_row_for_a_joint_the_clip_lacks_is_a_warning(tmp_path: Path, capsys) -> None:
    source, table, out = tmp_path / "in.bvh", tmp_path / "rig.tsv", tmp_path / "out.wrl"
    source.write_text(FOREIGN)
    table.write_text("bvh_joint\thanim_joint\nPelvis\tHumanoidRoot\nPelvsi\tl_hip\n")
    assert main(["bvh", str(source), "-o", str(out), "--map", str(table), "--scale", "1"]) == 0
    said = capsys.readouterr().err
    assert (
        f"{table}:3:1: warning: the joint table names joints the clip lacks: Pelvsi [B108]" in said
    )
    assert "    Pelvsi l_hip\n    ^" in said  # the row, as written


def test_a_map_file_that_is_missing_or_not_text_is_reported_as_other_inputs_are(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "in.bvh"
    source.write_text(FOREIGN)
    out = tmp_path / "out.wrl"
    table = tmp_path / "rig.tsv"
    table.write_bytes(b"bvh_joint\thanim_joint\nPel\xffvis\tHumanoidRoot\n")
    for path, expected in (
        (table, f"{table}:2:4: error: the joint table is not UTF-8"),
        (tmp_path / "none.tsv", "cannot read file: No such file"),
    ):
        assert main(["bvh", str(source), "-o", str(out), "--scale", "1", "--map", str(path)]) == 1
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err and "codec" not in err


@needs_clips
@pytest.mark.parametrize(
    ("edit", "args", "exit_code", "words"),
    [
        ((r"Frame Time:.*", "Frame Time: 3600"), [], 1, "the clip is too long to convert"),
        ((None, None), ["--fps", "100000"], 2, "--fps: 100000 frames/s makes"),
        ((r"Frame Time:.*", "Frame Time: 3600"), ["--fps", "1"], 1, "too long to convert"),
        ((r"OFFSET 0 20.6881 -0.73152", "OFFSET 0 1e308 -0.73152"), [], 1, "past 1e+09 m"),
    ],
    ids=["frame-time-of-an-hour", "fps-too-high", "hour-frames-at-1-fps", "overflowing-offsets"],
)
def test_a_clip_too_long_or_too_large_is_refused_before_it_is_made(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit, args, exit_code, words
) -> None:
    """B109 (an hour a frame: 18 million frames to write) and B110 are the file's; a clip
    made too long by --fps is the option's (exit 2)."""
    text = (MOCAP / "02_01.bvh").read_text()
    old, new = edit
    source = tmp_path / "in.bvh"
    source.write_text(text if old is None else re.sub(old, new, text, count=1))
    out = tmp_path / "out.wrl"
    assert main(["bvh", str(source), "-o", str(out), *args]) == exit_code
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and "RuntimeWarning" not in err
    assert not out.exists()


@needs_clips
def test_a_joint_name_no_vrml_name_can_hold_is_written_as_one(tmp_path: Path) -> None:
    """A Daz clip's leftEye (kept under its own name) called left.Eye: its DEF name must
    still be a VRML97 name, its Joint name stays as the clip has it."""
    source = tmp_path / "in.bvh"
    source.write_text((MOCAP / "02_03.bvh").read_text().replace("leftEye", "left.Eye"))
    out = tmp_path / "out.wrl"
    assert main(["bvh", str(source), "-o", str(out)]) == 0
    scene = vrmltools.load(out)  # raises on a bad DEF name
    (eye,) = [
        n for n in scene.walk(unique=True) if n.type == "Joint" and n.get("name") == "left.Eye"
    ]
    assert eye.name == "hanim_left_Eye"


def test_the_joint_table_is_an_input_never_overwritten(tmp_path: Path) -> None:
    table = tmp_path / "rig.tsv"
    table.write_text(SMALL_MAP)
    source = tmp_path / "in.bvh"
    source.write_text(SMALL_RIG)
    assert main(["bvh", str(source), "-o", str(table), "--force", "--map", str(table)]) == 2
    assert table.read_text() == SMALL_MAP


def test_a_mapping_error_about_one_joint_is_located_at_that_joint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source, table = tmp_path / "in.bvh", tmp_path / "rig.tsv"
    source.write_text(SMALL_RIG)
    table.write_text(SMALL_MAP)
    args = ["bvh", str(source), "-o", str(tmp_path / "out.wrl"), "--map", str(table)]
    assert main([*args, "--scale", "1"]) == 1
    line = SMALL_RIG.splitlines().index("  JOINT LeftUpLeg") + 1
    err = capsys.readouterr().err
    assert f"in.bvh:{line}:9: error: position channels on the non-root joint 'LeftUpLeg'" in err
    assert "  JOINT LeftUpLeg\n" in err and "[B106]" in err
