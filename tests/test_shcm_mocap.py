"""Our method against paper mode on real motion capture: a CMU walk as an H-Anim figure
2 m from the viewpoint, culled to a few rates, compared by forward kinematics (the error a
viewer sees, down the joint chains).  Skips without ../shared/mocap."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vrmltools.mocap.bvh import read_bvh
from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.mocap.skeletons import hanim_forward_kinematics, map_to_hanim, trim_lead_in
from vrmltools.shcm import DROPPED, ChannelFrames, apply_cull, cull_levels
from vrmltools.shcm.adapters import reconstruct
from vrmltools.shcm.priority import (
    chain_lengths,
    global_priority,
    joint_depths,
    local_priority,
    rd_weight,
)
from vrmltools.shcm.quantize import CodedSizeModel, Coding

CLIP = Path(__file__).resolve().parents[2] / "shared" / "mocap" / "02_01.bvh"
DISTANCE = 2.0
MODEL = CodedSizeModel(Coding(), packet_header_bits=96, channel_header_bits=16)
RATES = (4_000, 8_000, 20_000)

pytestmark = pytest.mark.skipif(not CLIP.is_file(), reason="../shared/mocap not present")


@pytest.fixture(scope="module")
def figure():
    skeleton = map_to_hanim(trim_lead_in(read_bvh(CLIP)))
    step = round(1 / (skeleton.frame_time * 30))
    return dataclasses.replace(
        skeleton,
        rotations=skeleton.rotations[::step][:61],
        translation=skeleton.translation[::step][:61],
    )


def packet(figure, start):
    times = np.arange(start, start + 31) / 30
    rotations = quaternion_to_axis_angle(figure.rotations[start : start + 31])
    root = ChannelFrames(0, "vector", times, figure.translation[start : start + 31])
    joints = [
        ChannelFrames(j + 1, "rotation", times, rotations[:, j]) for j in range(len(figure.joints))
    ]
    return [root, *joints]


def priorities(figure):
    names = figure.names
    parents = {
        n: (names[j.parent] if j.parent >= 0 else "")
        for n, j in zip(names, figure.joints, strict=True)
    }
    chains = chain_lengths(
        parents, {n: j.center for n, j in zip(names, figure.joints, strict=True)}
    )
    depths, gp = joint_depths(parents), global_priority(DISTANCE)
    fp = {
        0: local_priority(0) + gp,
        **{j + 1: local_priority(depths[n]) + gp for j, n in enumerate(names)},
    }
    weights = {
        0: rd_weight("vector", DISTANCE),
        **{j + 1: rd_weight("rotation", DISTANCE, chains[n]) for j, n in enumerate(names)},
    }
    return fp, weights


def joint_error_cm(figure, packets, results):
    rotations = np.tile([1.0, 0, 0, 0], (61, len(figure.joints), 1))
    translation = figure.translation.copy()
    for start, (channels, result) in zip((0, 30), zip(packets, results, strict=True), strict=True):
        for channel in channels:
            kept = result[channel.id]
            # a player holds a channel missing from a packet at its last value: frame 0
            shown = reconstruct(channel, (0, 30) if kept == DROPPED else kept)
            if kept == DROPPED:
                shown = np.repeat(shown[:1], 31, axis=0)
            if channel.id == 0:
                translation[start : start + 31] = shown
            else:
                rotations[start : start + 31, channel.id - 1] = shown
    reference, _ = hanim_forward_kinematics(figure)
    moved, _ = hanim_forward_kinematics(
        dataclasses.replace(figure, rotations=rotations, translation=translation)
    )
    return 100 * np.linalg.norm(moved - reference, axis=-1)


def test_rd_beats_paper_mode_and_errors_fall_with_rate(figure):
    packets = [packet(figure, 0), packet(figure, 30)]
    fp, weights = priorities(figure)
    errors = {}
    for name, method, switches in (("paper", "paper", {}), ("rd", "rd", {"early_drops": True})):
        levels = [
            cull_levels(p, RATES, MODEL, method, priorities=fp, weights=weights, **switches)
            for p in packets
        ]
        for k, rate in enumerate(RATES):
            results = [level[k] for level in levels]
            for channels, result in zip(packets, results, strict=True):
                assert MODEL(apply_cull(channels, result)) <= rate
            errors[name, rate] = joint_error_cm(figure, packets, results).mean()
    for rate in RATES:
        assert errors["rd", rate] <= errors["paper", rate] / 2, errors
    assert errors["rd", 20_000] < errors["rd", 8_000] < errors["rd", 4_000]
