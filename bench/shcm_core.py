"""SHCM culling on real motion capture, library level (no stream file yet).

Four CMU clips become four H-Anim characters at 2, 5, 12 and 30 m from the viewpoint,
with 29, 23, 21 and 11 channels (the paper's "Lovely Mimi" characters: HumanoidRoot
translation plus the shallowest joints' rotations), 30 frames/s, cut into packets of one
second with both edge frames.  Each packet is culled to ``rate x 1 s`` by paper mode and
by our method, decoded the way a player interpolates, and compared by forward kinematics:
world-space joint error per character, in cm.  A dropped channel holds the value it had
at the end of the previous packet (the rest pose before the first).

    PYTHONPATH=. python bench/shcm_core.py [--seconds 10] [--rates 6k,10k,18k,40k]

It prints one row per rate, method and coding.  The full benchmark of the issue
(``bench/shcm.py``) needs the stream format and the scene generator.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from vrmltools.mocap.bvh import read_bvh
from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.mocap.skeletons import (
    HanimSkeleton,
    hanim_forward_kinematics,
    map_to_hanim,
    trim_lead_in,
)
from vrmltools.shcm import DROPPED, ChannelFrames, SimpleSizeModel, budget_bits
from vrmltools.shcm.adapters import reconstruct
from vrmltools.shcm.levels import cull_levels
from vrmltools.shcm.priority import (
    chain_lengths,
    global_priority,
    hanim_depths,
    joint_depths,
    local_priority,
    rd_weight,
)
from vrmltools.shcm.quantize import PLAIN, CodedSizeModel, Coding
from vrmltools.shcm.types import SizeBits

MOCAP = Path(__file__).resolve().parents[2] / "shared" / "mocap"
CLIPS = (
    ("01_03.bvh", 0.0),
    ("14_08.bvh", 0.0),
    ("131_02.bvh", 0.0),
    ("01_03.bvh", 20.0),
)  # (file, start s)
DISTANCES_M = (2.0, 5.0, 12.0, 30.0)
CHANNELS = (29, 23, 21, 11)
FPS = 30
VARIANTS: tuple[tuple[str, str, dict[str, bool]], ...] = (
    ("paper", "paper", {}),
    ("rd", "rd", {}),
    ("rd+dyn", "rd", {"dynamic": True}),
    ("rd+early", "rd", {"early_drops": True}),
)
MODELS: dict[str, SizeBits] = {
    # a stream framing with float32 times and values
    "float32": SimpleSizeModel(packet_header_bits=96, channel_header_bits=32, value_bits=32),
    "quantized": CodedSizeModel(Coding(), packet_header_bits=96, channel_header_bits=16),
}


@dataclasses.dataclass
class Character:
    skeleton: HanimSkeleton
    animated: list[int]  # joint indices with a rotation channel
    distance: float


def load_character(
    clip: tuple[str, float], channels: int, distance: float, seconds: float
) -> Character:
    name, offset = clip
    skeleton = map_to_hanim(trim_lead_in(read_bvh(MOCAP / name)))
    step = round(1 / (skeleton.frame_time * FPS))
    first = round(offset / skeleton.frame_time)
    cut = slice(first, first + int(seconds * FPS) * step + 1, step)
    skeleton = dataclasses.replace(
        skeleton,
        rotations=skeleton.rotations[cut],
        translation=skeleton.translation[cut],
        frame_time=skeleton.frame_time * step,
    )
    depths = hanim_depths()
    order = sorted(
        range(len(skeleton.joints)), key=lambda j: (depths.get(skeleton.names[j], 99), j)
    )
    animated = sorted(order[: channels - 1])  # one channel is the root translation
    still = [j for j in range(len(skeleton.joints)) if j not in animated]
    rotations = skeleton.rotations.copy()
    rotations[:, still] = [1.0, 0.0, 0.0, 0.0]  # joints without a channel do not move
    return Character(dataclasses.replace(skeleton, rotations=rotations), animated, distance)


def channels_of(characters: list[Character], start: int, stop: int) -> list[ChannelFrames]:
    times = np.arange(start, stop + 1) / FPS
    out = []
    for c, ch in enumerate(characters):
        axis_angle = quaternion_to_axis_angle(ch.skeleton.rotations[start : stop + 1])
        out.append(
            ChannelFrames(c * 100, "vector", times, ch.skeleton.translation[start : stop + 1])
        )
        out.extend(
            ChannelFrames(c * 100 + 1 + j, "rotation", times, axis_angle[:, j]) for j in ch.animated
        )
    return out


def priorities_and_weights(
    characters: list[Character],
) -> tuple[dict[int, float], dict[int, float]]:
    fp, weights = {}, {}
    for c, ch in enumerate(characters):
        names = ch.skeleton.names
        parents = {
            names[i]: (names[j.parent] if j.parent >= 0 else "")
            for i, j in enumerate(ch.skeleton.joints)
        }
        centers = {names[i]: j.center for i, j in enumerate(ch.skeleton.joints)}
        depths, chains = joint_depths(parents), chain_lengths(parents, centers)
        gp = global_priority(ch.distance)
        fp[c * 100] = local_priority(0) + gp
        weights[c * 100] = rd_weight("vector", ch.distance)
        for j in ch.animated:
            fp[c * 100 + 1 + j] = local_priority(depths[names[j]]) + gp
            weights[c * 100 + 1 + j] = rd_weight("rotation", ch.distance, chains[names[j]])
    return fp, weights


def decoded(characters, packets, results):
    """Per character, the rotations and translation a player shows at every frame."""
    shown = [
        (
            np.tile([1.0, 0, 0, 0], (*ch.skeleton.rotations.shape[:2], 1)),
            ch.skeleton.translation.copy(),
        )
        for ch in characters
    ]
    held: dict[int, np.ndarray] = {}
    for (start, stop), channels, result in zip(
        packets, channels_of_all(characters, packets), results, strict=True
    ):
        for channel in channels:
            c, j = divmod(channel.id, 100)
            kept = result[channel.id]
            if kept == DROPPED:
                values = np.repeat(
                    held.get(channel.id, _rest(channel))[None], stop - start + 1, axis=0
                )
            else:
                values = reconstruct(channel, kept)
            held[channel.id] = values[-1]
            rotations, translation = shown[c]
            if j == 0:
                translation[start : stop + 1] = values
            else:
                rotations[start : stop + 1, j - 1] = values
    return shown


def _rest(channel: ChannelFrames) -> np.ndarray:
    return np.array([1.0, 0, 0, 0]) if channel.kind == "rotation" else channel.values[0]


def channels_of_all(characters, packets):
    return [channels_of(characters, a, b) for a, b in packets]


def joint_errors_cm(character: Character, rotations, translation) -> np.ndarray:
    reference, _ = hanim_forward_kinematics(character.skeleton)
    moved = dataclasses.replace(character.skeleton, rotations=rotations, translation=translation)
    positions, _ = hanim_forward_kinematics(moved)
    return 100 * np.linalg.norm(positions - reference, axis=-1).ravel()


SWITCHES = (
    ("float64 everywhere", PLAIN),
    ("+ smallest-three rotations (12 bits)", Coding(12, None, None, False)),
    ("+ vectors in a per-packet range (16 bits)", Coding(12, 16, None, False)),
    ("+ frame numbers for times", Coding(12, 16, FPS, False)),
    ("+ constant channels sent once", Coding(12, 16, FPS, True)),
)


def print_coding_switches(all_channels: list[list[ChannelFrames]]) -> None:
    """What each quantizer buys on the full-frame scene (largest packet, kbit)."""
    print("full-frame rate by coding switch (largest 1 s packet, 96 + 16 bits framing):")
    for name, coding in SWITCHES:
        model = CodedSizeModel(coding, packet_header_bits=96, channel_header_bits=16)
        print(f"  {name:44} {max(model(ch) for ch in all_channels) / 1000:8.1f} kbps")


def parse_rate(text: str) -> float:
    return float(text[:-1]) * 1000 if text.lower().endswith("k") else float(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rates", default="6k,10k,18k,40k")
    args = parser.parse_args(argv)
    if not MOCAP.is_dir():
        print(f"no mocap clips at {MOCAP}", file=sys.stderr)
        return 1
    characters = [
        load_character(*spec, args.seconds)
        for spec in zip(CLIPS, CHANNELS, DISTANCES_M, strict=True)
    ]
    frames = min(len(c.skeleton.translation) for c in characters)
    packets = [(a, min(a + FPS, frames - 1)) for a in range(0, frames - 1, FPS)]
    rates = [parse_rate(r) for r in args.rates.split(",")]
    budgets = [budget_bits(r, 1.0) for r in rates]
    fp, weights = priorities_and_weights(characters)
    all_channels = channels_of_all(characters, packets)
    print(
        f"{len(fp)} channels, {len(packets)} packets of 1 s, {FPS} fps; distances {DISTANCES_M} m"
    )
    print_coding_switches(all_channels)
    print(
        "coding    method       rate  raw_kbps  max_packet/budget  cull_ms  "
        + "  ".join(f"mean/max cm @{d:g}m" for d in DISTANCES_M)
    )
    for coding, model in MODELS.items():
        raw = max(model(ch) for ch in all_channels) / 1000
        for name, method, switches in VARIANTS:
            t0 = time.perf_counter()
            levels = [
                cull_levels(ch, budgets, model, method, priorities=fp, weights=weights, **switches)
                for ch in all_channels
            ]
            ms = (time.perf_counter() - t0) * 1000 / len(packets)
            for k, rate in enumerate(rates):
                results = [level[k] for level in levels]
                worst = max(
                    model([c.subset(r[c.id]) for c in ch if r[c.id] != DROPPED])
                    for ch, r in zip(all_channels, results, strict=True)
                )
                shown = decoded(characters, packets, results)
                errors = [joint_errors_cm(c, *s) for c, s in zip(characters, shown, strict=True)]
                cells = "  ".join(f"{e.mean():7.2f}/{e.max():6.2f}      " for e in errors)
                print(
                    f"{coding:9} {name:10} {rate / 1000:5.0f}k  {raw:8.1f}  "
                    f"{worst:7d}/{budgets[k]:<7d}  {ms:7.1f}  {cells}"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
