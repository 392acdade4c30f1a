"""The paper-sized benchmark scene: 99 channels counted as ROUTE chains
``TimeSensor -> interpolator -> target``, 60 s at 30 frames/s, clean in both readers."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from oracle import TOVRMLX3D, tovrmlx3d_summary

import vrmltools
from vrmltools.mocap.paper_scene import CHARACTERS, EYE
from vrmltools.mocap.skeletons import hanim_parents
from vrmltools.model.scene import Node, Scene

ROOT = Path(__file__).resolve().parents[1]
MOCAP = ROOT.parent / "shared" / "mocap"
pytestmark = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")


def generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "gen", ROOT / "corpus" / "generate_paper_scene.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("paper") / "lovely_mimi.wrl"
    assert generator().main(["-o", str(out), "--mocap", str(MOCAP)]) == 0
    return out


@pytest.fixture(scope="module")
def scene(world: Path) -> Scene:
    return vrmltools.load(world)


def chains(scene: Scene) -> list[tuple[Node, Node, Node]]:
    """(TimeSensor, interpolator, target) for every complete animation chain."""
    clocks = {
        r.target_node.name: r.source_node
        for r in scene.routes
        if r.source_node is not None
        and r.target_node is not None
        and r.source_node.type == "TimeSensor"
        and (r.source_field, r.target_field) == ("fraction_changed", "set_fraction")
    }
    return [
        (clocks[r.source], r.source_node, r.target_node)
        for r in scene.routes
        if r.source in clocks and r.source_field == "value_changed" and r.target_node is not None
        if r.source_node is not None
    ]


def owner(target: Node, scene: Scene) -> str:
    for humanoid in (n for n in scene if n.type == "Humanoid"):
        if any(target is joint for joint in humanoid["joints"]):
            return humanoid["name"]
    return "camera and light" if target.type in ("Viewpoint", "PointLight") else "objects"


def test_99_channels_in_the_papers_split(scene: Scene) -> None:
    found = chains(scene)
    per_owner = Counter(owner(target, scene) for _, _, target in found)
    names = [f"{'abcd'[i]}_{c.clip}" for i, c in enumerate(CHARACTERS)]
    assert [per_owner[n] for n in names] == [29, 23, 21, 11]
    assert per_owner["objects"] == 12 and per_owner["camera and light"] == 3
    assert len(found) == sum(per_owner.values()) == 99
    objects = Counter(i.type for _, i, t in found if owner(t, scene) == "objects")
    kinds = ["PositionInterpolator", "OrientationInterpolator", "ColorInterpolator"]
    assert objects == Counter({k: 3 for k in [*kinds, "ScalarInterpolator"]})


def test_60_seconds_at_30_fps_looping(scene: Scene) -> None:
    found = chains(scene)
    for clock, interpolator, _ in found:
        assert clock["loop"] is True and clock["cycleInterval"] == 60.0
        key = interpolator["key"]
        assert key.shape == (1801,) and key[0] == 0 and key[-1] == 1
        np.testing.assert_allclose(np.diff(key) * 60, 1 / 30, atol=1e-4)
        assert len(interpolator["keyValue"]) == 1801
    assert len({id(c) for c, _, _ in found}) == 5  # one per character, one for the rest


def test_characters_stand_at_their_distances(scene: Scene) -> None:
    for humanoid in (n for n in scene if n.type == "Humanoid"):
        root = humanoid["humanoidBody"][0]
        start = np.add(humanoid["translation"], root["center"])
        start += next(n for n in scene.routes if n.target == root.name).source_node["keyValue"][0]
        distance = np.hypot(start[0] - EYE[0], start[2] - EYE[2])
        clip = humanoid["name"].split("_", 1)[1]
        expected = next(c.distance for c in CHARACTERS if c.clip == clip)
        assert distance == pytest.approx(expected, abs=1e-4)


def test_joint_names_are_hanim_1_1(scene: Scene) -> None:
    joints = [n for n in scene if n.type == "Joint"]
    assert joints and {n["name"] for n in joints} <= set(hanim_parents())
    assert all(n.name.endswith("hanim_" + n["name"]) for n in joints)


def test_reads_without_diagnostics(scene: Scene) -> None:
    assert scene.diagnostics == []


@pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d not installed")
def test_tovrmlx3d_reads_it(world: Path, scene: Scene) -> None:
    summary = tovrmlx3d_summary(world, timeout=120)
    assert summary.warnings == () and summary.complete
    assert summary.route_count == len(scene.routes) == 2 * 99
    assert summary.node_counts["Humanoid"] == 4


def test_same_clips_same_bytes(tmp_path: Path) -> None:
    gen = generator()
    first, second = tmp_path / "1.wrl", tmp_path / "2.wrl"
    for out in (first, second):
        assert gen.main(["-o", str(out), "--mocap", str(MOCAP), "--duration", "1"]) == 0
    assert first.read_bytes() == second.read_bytes()
    assert gen.main(["-o", str(first), "--mocap", str(MOCAP)]) == 2  # exists, no --force


def test_other_length_and_rate(tmp_path: Path) -> None:
    out = tmp_path / "short.wrl"
    assert (
        generator().main(["-o", str(out), "--mocap", str(MOCAP), "--duration", "2", "--fps", "25"])
        == 0
    )
    found = chains(vrmltools.load(out))
    assert len(found) == 99
    assert {len(i["key"]) for _, i, _ in found} == {51}
    assert {c["cycleInterval"] for c, _, _ in found} == {2.0}
