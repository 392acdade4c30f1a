"""The humanoids ``vrmltools bvh`` and the paper-scene generator write are H-Anim 1.1
conformant (the checker and the writer checked against each other)."""

from __future__ import annotations

from pathlib import Path

import pytest

import vrmltools
from corpus import MOCAP
from vrmltools.hanim.checker import check_humanoids
from vrmltools.mocap.bvh import read_bvh
from vrmltools.mocap.convert import convert_bvh
from vrmltools.mocap.paper_scene import paper_scene
from vrmltools.writers.vrml97 import dump

CLIPS = sorted(MOCAP.glob("*.bvh")) if MOCAP.is_dir() else []
# what the writer leaves out on purpose: extra Sites at the eyes' End Sites (H128)
EXPECTED_WARNINGS = {"H128"}
EXTRA_SITES = {"l_eyeball_tip", "r_eyeball_tip"}  # no H-Anim 1.1 tip stands for them


@pytest.mark.parametrize("clip", CLIPS, ids=[c.name for c in CLIPS])
def test_converted_clip_is_a_conformant_humanoid(clip: Path) -> None:
    written = dump(convert_bvh(read_bvh(clip), filename=str(clip)).scene)
    report = check_humanoids(vrmltools.parse(written, f"{clip.stem}.wrl"))
    assert len(report.humanoids) == 1
    assert report.conformant, [str(d) for d in report.diagnostics if d.is_error]
    assert report.codes <= EXPECTED_WARNINGS
    extra = {d.message.split("'")[1] for d in report.diagnostics if d.code == "H128"}
    assert extra <= EXTRA_SITES  # every other End Site is the standard tip of its chain
    humanoid = report.humanoids[0]
    assert humanoid.version == "1.1" and humanoid.animated


@pytest.mark.skipif(not CLIPS, reason="../shared/mocap not present")
def test_paper_scene_humanoids_are_conformant_and_animated_as_generated() -> None:
    scene = vrmltools.parse(dump(paper_scene(MOCAP)), "lovely_mimi.wrl")
    report = check_humanoids(scene)
    assert report.conformant and report.codes <= EXPECTED_WARNINGS
    # 29, 23, 21 and 11 channels: a PositionInterpolator on HumanoidRoot plus rotations
    assert sorted(len(h.animated) for h in report.humanoids) == [10, 20, 22, 28]
