"""Stream benchmark: split and decode of a long, many-channel, full-frame animation.

The scene is synthetic (7 limbs of 14 nested joints, one root position channel plus 98 rotation
channels = 99 channels, 30 frames a second for 60 s, as motion capture delivers) unless
``--input`` names a world.  Reports seconds and the real-time factor (stream seconds per
second of work) for ``split`` and ``decode``, and the time to decode one packet into
values (it must stay far under a frame time, 33 ms at 30 fps).

    PYTHONPATH=. python bench/stream.py [--seconds 60] [--fps 30] [--joints 98] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vrmltools.io import write_text
from vrmltools.stream.decode import decode_scene
from vrmltools.stream.pack import Reader, unpack_header, unpack_lenient, unpack_packet
from vrmltools.stream.packets import DataPacket, sample_packet
from vrmltools.stream.split import split_file
from vrmltools.syntax.reader import load
from vrmltools.writers.vrml97 import dump

LIMB = 14  # joints per limb: 98 joints are 7 limbs


def synthetic_world(seconds: float, fps: float, joints: int, seed: int = 1) -> str:
    """A joint chain swinging at full frame rate: ``1 + joints`` channels."""
    rng = np.random.RandomState(seed)
    frames = round(seconds * fps) + 1
    key = np.linspace(0.0, 1.0, frames)
    t = key * seconds
    lines = ["#VRML V2.0 utf8", "DEF Root Transform { children ["]
    for start in range(0, joints, LIMB):  # limbs of LIMB nested joints, like a skeleton
        limb = range(start, min(start + LIMB, joints))
        lines.extend(f"DEF J{j} Transform {{ translation 0 0.1 0 children [" for j in limb)
        lines.append("Shape { geometry Box { size 0.05 0.05 0.05 } }")
        lines.append("] }" * len(limb))
    lines.append("] }")
    lines.append(f"DEF Clock TimeSensor {{ cycleInterval {seconds:g} loop TRUE }}")
    keys = " ".join(f"{k:.6f}" for k in key)
    path = np.stack([np.sin(t), 0.1 * np.cos(3 * t), np.cos(t)], -1)
    lines.append(f"DEF RootPos PositionInterpolator {{ key [ {keys} ] keyValue [")
    lines.append(", ".join(" ".join(f"{v:.5f}" for v in row) for row in path) + " ] }")
    routes = [
        "ROUTE Clock.fraction_changed TO RootPos.set_fraction",
        "ROUTE RootPos.value_changed TO Root.set_translation",
    ]
    for j in range(joints):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = 0.6 * np.sin(t * rng.uniform(0.5, 3.0) + rng.uniform(0, math.tau))
        values = ", ".join(f"{axis[0]:.5f} {axis[1]:.5f} {axis[2]:.5f} {a:.5f}" for a in angle)
        lines.append(f"DEF R{j} OrientationInterpolator {{ key [ {keys} ] keyValue [ {values} ] }}")
        routes += [
            f"ROUTE Clock.fraction_changed TO R{j}.set_fraction",
            f"ROUTE R{j}.value_changed TO J{j}.set_rotation",
        ]
    return "\n".join(lines + routes) + "\n"


def best(runs: int, work: Callable[[], None]) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def packet_decode_times(data: bytes) -> list[float]:
    """Seconds to read one packet from the bytes and sample every channel at its middle."""
    reader = Reader(data)
    header = unpack_header(reader)
    rows = {c.number: c for c in header.channels}
    widths = {n: c.width for n, c in rows.items()}
    offsets = [offset for _, offset, _ in unpack_lenient(data).places]
    out = []
    for offset in [offsets[0], *offsets]:  # the first, once more, warms numpy's caches up
        start = time.perf_counter()
        packet, _ = unpack_packet(reader, offset, widths)
        assert isinstance(packet, DataPacket)
        values = sample_packet(packet, rows, np.array([packet.time + packet.duration / 2]))
        assert len(values) == len(rows)
        out.append(time.perf_counter() - start)
    return out[1:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--joints", type=int, default=98)
    parser.add_argument("--packet", type=float, default=1.0)
    parser.add_argument("--input", help="benchmark this world instead of the synthetic one")
    parser.add_argument("--repeat", type=int, default=1, help="best of R runs")
    parser.add_argument("--json", metavar="OUT", help="also write the numbers as JSON")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(args.input) if args.input else Path(tmp) / "bench.wrl"
        if not args.input:
            write_text(source, synthetic_world(args.seconds, args.fps, args.joints))
        out = Path(tmp) / "out"
        out.mkdir()
        paths: list[str] = []

        def split() -> None:
            paths[:] = split_file(str(source), str(out), packet=args.packet)[:2]

        split_s = best(args.repeat, split)
        structure, vas = paths
        data = Path(vas).read_bytes()

        def decode() -> None:
            decoded = decode_scene(load(structure), data, vas)
            write_text(Path(tmp) / "decoded.wrl", dump(decoded.scene))

        decode_s = best(args.repeat, decode)
        header = unpack_header(Reader(data))
        duration = float(header.info["duration"])
        packets = packet_decode_times(data)
    result = {
        "input": str(args.input or "synthetic"),
        "channels": len(header.channels),
        "duration_s": duration,
        "fps": args.fps,
        "vas_bytes": len(data),
        "packets": len(packets),
        "split_s": split_s,
        "split_realtime_factor": duration / split_s,
        "decode_s": decode_s,
        "decode_realtime_factor": duration / decode_s,
        "packet_decode_median_ms": 1000 * statistics.median(packets),
        "packet_decode_max_ms": 1000 * max(packets),
        "frame_time_ms": 1000 / args.fps,
    }
    print(
        f"{result['channels']} channels, {duration:g} s at {args.fps:g} fps, "
        f"{len(data) / 1e6:.2f} MB .vas in {len(packets)} packets\n"
        f"split   {split_s:7.3f} s   real-time factor {result['split_realtime_factor']:7.1f}\n"
        f"decode  {decode_s:7.3f} s   real-time factor {result['decode_realtime_factor']:7.1f}\n"
        f"one packet into values: median {result['packet_decode_median_ms']:.2f} ms, "
        f"max {result['packet_decode_max_ms']:.2f} ms (frame time {result['frame_time_ms']:.1f} ms)"
    )
    if args.json:
        write_text(args.json, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
