"""SHCM on the paper-sized scene (10 s of it): priorities follow distance and depth, every
level's decode differs from the original less as the rate rises, and rd beats paper mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vrmltools.anim.channels import extract
from vrmltools.anim.diff import diff_scenes
from vrmltools.mocap.paper_scene import paper_scene
from vrmltools.shcm.scene import scene_priorities
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.decode import decode_scene
from vrmltools.stream.pack import pack, pack_packets
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse
from vrmltools.writers.vrml97 import dump

MOCAP = Path(__file__).resolve().parents[2] / "shared" / "mocap"
pytestmark = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
RATES = (40000.0, 18000.0, 10000.0)


@pytest.fixture(scope="module")
def text() -> str:
    return dump(paper_scene(MOCAP, duration=10))


def nearest_mean(original: str, decoded: str) -> float:
    report = diff_scenes(parse(original), parse(decoded))
    (near,) = [j for j in report.joints if j.hierarchy.startswith("a_") and j.kind == "joints"]
    return float(near.errors.mean())


@pytest.fixture(scope="module")
def levels(text: str) -> dict[str, list[float]]:
    out = {}
    for method in ("rd", "paper"):
        result = split_scene(parse(text), rates=RateOptions(RATES, method=method))
        data = pack(result.stream)
        for size, packet in zip(pack_packets(result.stream), result.stream.packets, strict=True):
            assert len(size) * 8 <= RATES[packet.level] * packet.duration  # every packet fits
        structure = dump(result.structure)
        out[method] = [
            nearest_mean(text, dump(decode_scene(parse(structure), data, level=k).scene))
            for k in range(len(RATES))
        ]
    return out


def test_errors_fall_as_the_rate_rises(levels):
    for method, errors in levels.items():
        assert errors[0] < errors[1] < errors[2], method


def test_rd_beats_paper_mode_at_every_rate(levels):
    assert all(r < p for r, p in zip(levels["rd"], levels["paper"], strict=True))


def test_priorities_fall_with_distance_and_depth(text):
    scene = parse(text)
    ranks = scene_priorities(scene, extract(scene).channels, np.array([0.0, 1.0]))
    by_name = {p.names[0]: p for p in ranks.places}
    roots = [by_name[f"{c}_hanim_HumanoidRoot.translation"] for c in "abcd"]
    for root, placed in zip(roots, (2, 5, 12, 30), strict=True):
        assert root.distance == pytest.approx(placed, rel=0.1)  # the nearest in packet 0
    fp = ranks.priorities(0)
    assert [fp[r.id] for r in roots] == sorted((fp[r.id] for r in roots), reverse=True)
    assert fp[by_name["a_hanim_l_knee.rotation"].id] < fp[by_name["a_hanim_l_hip.rotation"].id]
