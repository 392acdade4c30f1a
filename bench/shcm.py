"""SHCM benchmark: the paper-sized scene through ``split --rate`` and back, per method and level.

The scene is :func:`vrmltools.mocap.paper_scene.paper_scene` (4 humanoids from CMU motion
capture at 2, 5, 12 and 30 m, 99 channels, 60 s at 30 frames/s), made in memory from
``../shared/mocap``.  For each method it splits the scene at every rate at once (one
``.vas``), decodes every level and compares it with the original at every frame:

* the raw full-frame rate (largest lossless float64 packet, and the same packet quantized
  with nothing culled), and each level's largest packet against its budget (real bytes,
  header and CRC included);
* world-space joint error per character by forward kinematics at its H-Anim Joints (max,
  mean, p99, cm; the issue's measure), the same at every named point with the Sites (finger,
  toe and skull tips) included (mean, max), and an ACL-style virtual-vertex error (three
  points ``VIRTUAL_VERTEX_M`` from each joint on its local axes, the largest of the three
  distances; max and mean, cm);
* encode (parse, split: extract, packetize, priorities, culling, pack) and decode (unpack
  and rebuild one level's Interpolators) speed as multiples of real time, the best of
  ``--repeat`` runs, timed in a process of their own (``bench/shcm_timing.py``), and the
  reference timed right after each method's timings: ``tovrmlx3d`` (Castle Game Engine)
  reading the same scene file and writing it as X3D, when it is installed.  Machines here
  differ by 2x from day to day and change speed within a minute; the encode's ratio to the
  conversion of its own moment moves far less.

The methods are ``METHODS``: paper mode, paper mode with dynamic priority (``split
--dynamic``: each packet's motion folded into FP), rd (the default: the nearest
Humanoid's Joints held within 5 cm where the budget allows), rd's culls alone
(``rd-unguarded``, ``--max-error off``) and those without one of their pieces each, and
rd's culls with the nearest character favoured by hand correction instead
(``rd-nearest+2``, ``--priorities`` of ``a_* +2``: what meeting the 10 kbit/s targets
that way costs the others).

It draws the rate-distortion curves (nearest character's mean and max joint error against
kbps, one line per method) to ``bench/out/shcm_rd.png`` (needs matplotlib, the ``plot``
extra).

    PYTHONPATH=. python bench/shcm.py [--seconds 60] [--rates 6k,8k,...,40k] [--packet 1]
        [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from subprocess import DEVNULL

import numpy as np

from vrmltools.anim.channels import Channel, extract
from vrmltools.anim.diff import animated_fields, world_matrices
from vrmltools.mocap.paper_scene import paper_scene
from vrmltools.model.scene import Node, Scene
from vrmltools.shcm.priority import parse_priority_rules
from vrmltools.shcm.scene import eye_positions
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.pack import pack, pack_packets, unpack_lenient
from vrmltools.stream.packets import DataPacket, channels_from_packets
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse
from vrmltools.writers.vrml97 import dump

ROOT = Path(__file__).resolve().parents[1]
MOCAP = ROOT.parent / "shared" / "mocap"
OUT = ROOT / "bench" / "out"
VIRTUAL_VERTEX_M = 0.1  # ACL measures a shell of virtual vertices around each joint
TARGET_RATE = 10000.0
PACKET_S = [1.0]  # seconds per packet (--packet)
METHODS: dict[str, dict[str, object]] = {
    "paper": {"method": "paper"},
    "paper-dynamic": {"method": "paper", "dynamic": True},
    "rd": {"method": "rd", "early_drops": True},
    "rd-unguarded": {"method": "rd", "early_drops": True, "max_error": None},
    "rd-no-early-drops": {"method": "rd", "early_drops": False, "max_error": None},
    "rd-level-quantizer": {"method": "rd", "adaptive": False, "max_error": None},
    "rd-no-refit": {"method": "rd", "early_drops": True, "refit": False, "max_error": None},
    "rd-nearest+2": {"method": "rd", "early_drops": True, "max_error": None},
}
# rd is ``split --rate``'s default: rd's culls with the nearest Humanoid's Joints held
# within 5 cm where the budget allows (vrmltools.stream.guard; ``--max-error 5cm`` is the
# same); rd-unguarded is ``--max-error off``, rd's culls alone, and the pieces of rd are
# measured against it (without early drops, with the level's quantizer, without refit).
# Hand corrections (``--priorities``) of a method: the nearest character favoured by e^2 shows
# what its error at 10 kbit/s costs the others.
PRIORITIES: dict[str, str] = {"rd-nearest+2": "a_* +2"}


@dataclass
class Row:
    method: str
    rate: float
    largest_bits: int
    budget_bits: int
    errors: dict[str, dict[str, float]]  # character -> max/mean/p99/vv_max/vv_mean, cm


def parse_rate(text: str) -> float:
    scale = {"k": 1e3, "m": 1e6}.get(text[-1:].lower(), 1.0)
    return float(text[:-1] if scale != 1.0 else text) * scale


def characters(scene: Scene) -> list[Node]:
    return [
        n for n in scene.nodes if n.type == "Humanoid" or (n.name and n.name.endswith("humanoid"))
    ]


def character_poses(scene: Scene, channels: list[Channel], t: np.ndarray) -> dict[str, dict]:
    keyed = [c for c in channels if c.keys.size]  # a level may have sent a channel no keys
    animated = animated_fields(scene, keyed, t)
    return {str(root.name): world_matrices(root, animated, t.size) for root in characters(scene)}


def joint_names(scene: Scene) -> set[str]:
    """The DEF names of H-Anim Joints: the issue's "joint error" is measured at these; the
    Sites (finger, toe and skull tips) and the Humanoid are measured besides them."""
    return {name for name, node in scene.defs.items() if node.type == "Joint"}


AXES = np.eye(3) * VIRTUAL_VERTEX_M


def pose_errors(
    reference: dict, decoded: dict, joints: set[str], nearness: dict[str, np.ndarray]
) -> dict[str, dict[str, float]]:
    """Per character, in cm: at its Joints mean/p99/max, at every named point (Sites
    included) ``all_mean``/``all_max``, and the virtual-vertex error ``vv_mean``/``vv_max``;
    ``max_near`` is the Joints' max as a visual angle, in cm at the character's nearest
    distance (each frame's error times ``nearness``, that distance over the frame's)."""
    out = {}
    for name, poses in reference.items():
        mine = decoded[name]
        common = [j for j in poses if j in mine]
        a = np.stack([poses[j] for j in common], axis=1)  # (n, J, 4, 4)
        b = np.stack([mine[j] for j in common], axis=1)
        point = 100 * np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)
        joint = point[:, [j in joints for j in common]]
        va = np.einsum("njik,vk->njvi", a[..., :3, :3], AXES) + a[..., None, :3, 3]
        vb = np.einsum("njik,vk->njvi", b[..., :3, :3], AXES) + b[..., None, :3, 3]
        virtual = 100 * np.linalg.norm(va - vb, axis=-1).max(axis=-1)
        out[name] = {
            "max": float(joint.max()),
            "mean": float(joint.mean()),
            "p99": float(np.percentile(joint, 99)),
            "all_max": float(point.max()),
            "all_mean": float(point.mean()),
            "vv_max": float(virtual.max()),
            "vv_mean": float(virtual.mean()),
            "max_near": float((joint.max(axis=1) * nearness[name]).max()),
        }
    return out


def nearness(scene: Scene, channels: list[Channel], reference: dict, t: np.ndarray) -> dict:
    """Per character, its nearest distance from the viewpoint over its distance at each
    frame (the viewpoint as ``split`` sees it: its position channel, when it has one)."""
    eye = eye_positions(scene, channels, t)
    out = {}
    for name, poses in reference.items():
        root = next(j for j in poses if j.endswith("HumanoidRoot"))
        distance = np.linalg.norm(poses[root][:, :3, 3] - eye, axis=1)
        out[name] = distance.min() / distance
    return out


def raw_rates(text: str, seconds: float) -> tuple[float, float]:
    """kbps of the largest full-frame packet: lossless float64, and quantized uncut."""
    lossless = split_scene(parse(text)).stream
    worst = max(len(p) for p in pack_packets(lossless)) * 8 / 1000
    uncut = split_scene(parse(text), rates=RateOptions((1e9,), max_error=None)).stream
    quantized = max(len(p) for p in pack_packets(uncut)) * 8 / 1000
    return worst, quantized


@dataclass(frozen=True)
class Speed:
    """A method's times, the best of ``--repeat`` each, in seconds: the encode with the
    culling in one process and with ``split``'s default of ``jobs`` processes, each level's
    encode alone in one process (``split`` at that rate only), the parse inside each, and
    the decode of a level (the mean over the levels); and ``tovrmlx3d_s``, the reference
    timed right after them (None without it): the machines here change speed within a
    minute, so each method is compared with the reference of its own moment."""

    encode_s: float
    encode_jobs_s: float
    jobs: int
    level_encode_s: tuple[float, ...]
    parse_s: float
    decode_s: float
    tovrmlx3d_s: float | None = None


def run_method(
    name: str,
    scene: Path,
    rates: tuple[float, ...],
    t: np.ndarray,
    reference: dict,
    near: dict,
    repeat: int,
) -> tuple[list[Row], Speed]:
    """The method's rows and its times (timed in a process of their own:
    ``bench/shcm_timing.py``)."""
    options = RateOptions(rates, **METHODS[name])  # type: ignore[arg-type]
    rules = parse_priority_rules(PRIORITIES.get(name, ""))
    result = split_scene(
        parse(scene.read_text(encoding="utf-8")), packet=PACKET_S[0], rates=options, rules=rules
    )
    joints = joint_names(result.structure)
    # what the structure animates itself (Interpolators whose value never changes)
    kept = extract(result.structure, strippable=False).channels
    data = pack(result.stream)
    sizes = pack_packets(result.stream)
    rows = []
    for k, rate in enumerate(rates):
        channels = channels_from_packets(unpack_lenient(data, level=k).stream, k)
        bits = [
            len(b) * 8
            for b, p in zip(sizes, result.stream.packets, strict=True)
            if isinstance(p, DataPacket) and p.level == k
        ]
        budget = int(rate * result.stream.packet_duration)
        poses = character_poses(result.structure, channels + kept, t)
        errors = pose_errors(reference, poses, joints, near)
        rows.append(Row(name, rate, max(bits), budget, errors))
    stream = scene.with_suffix(".vas")
    stream.write_bytes(data)
    speed = timings(name, scene, stream, rates, repeat)
    return rows, replace(speed, tovrmlx3d_s=reference_seconds(scene, repeat))


def reference_seconds(scene: Path, repeat: int) -> float | None:
    """Best wall time of ``tovrmlx3d SCENE`` (read the VRML97 file, write it as X3D to
    /dev/null) over ``repeat`` runs; None when it is not installed or fails."""
    tool = shutil.which("tovrmlx3d")
    if tool is None:
        return None
    best = None
    for _ in range(repeat):
        start = time.perf_counter()
        done = subprocess.run([tool, str(scene)], stdout=DEVNULL, stderr=DEVNULL, check=False)
        took = time.perf_counter() - start
        if done.returncode != 0:
            return None
        best = took if best is None else min(best, took)
    return best


def timings(name: str, scene: Path, stream: Path, rates: tuple[float, ...], repeat: int) -> Speed:
    """``bench/shcm_timing.py`` for one method."""
    job = {
        "rates": rates,
        "packet": PACKET_S[0],
        "repeat": repeat,
        "options": METHODS[name],
        "priorities": PRIORITIES.get(name, ""),
    }
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    timer = ROOT / "bench" / "shcm_timing.py"
    done = subprocess.run(
        [sys.executable, str(timer), str(scene), str(stream), json.dumps(job)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    found = json.loads(done.stdout)
    return Speed(
        found["encode_s"],
        found["encode_jobs_s"],
        found["jobs"],
        tuple(found["level_encode_s"]),
        found["parse_s"],
        sum(found["decode_s"]) / len(rates),
    )


def plot(rows: list[Row], nearest: str, path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no plot (pip install 'vrmltools[plot]')", file=sys.stderr)
        return False
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for method in dict.fromkeys(r.method for r in rows):
        mine = [r for r in rows if r.method == method]
        kbps = [r.rate / 1000 for r in mine]
        left.plot(kbps, [r.errors[nearest]["mean"] for r in mine], marker="o", label=method)
        right.plot(kbps, [r.errors[nearest]["max"] for r in mine], marker="o", label=method)
    for axis, what, target in ((left, "mean", 1.0), (right, "max", 5.0)):
        axis.axhline(target, color="grey", linestyle=":", label="targets: 1 cm mean, 5 cm max")
        axis.axvline(TARGET_RATE / 1000, color="grey", linestyle="--", linewidth=0.8)
        axis.set_yscale("log")
        axis.set_xlabel("rate (kbps)")
        axis.set_ylabel(f"{what} joint error, nearest character (cm)")
        axis.grid(True, which="both", alpha=0.3)
    # one legend beside both panels: inside either it hid the paper-mode lines
    fig.legend(*left.get_legend_handles_labels(), loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.suptitle("SHCM rate-distortion on the paper-sized scene (99 channels, 30 fps)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rates", default="6k,8k,10k,14k,18k,25k,32k,40k")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--packet", type=float, default=1.0, help="seconds per packet (1)")
    parser.add_argument("--plot", default=str(OUT / "shcm_rd.png"), metavar="PNG")
    parser.add_argument("--json", metavar="OUT", help="also write the numbers as JSON")
    parser.add_argument(
        "--repeat", type=int, default=1, help="timings: the best of this many runs (1)"
    )
    args = parser.parse_args(argv)
    if not MOCAP.is_dir():
        print(f"no mocap clips at {MOCAP}", file=sys.stderr)
        return 1
    rates = tuple(parse_rate(r) for r in args.rates.split(","))
    PACKET_S[0] = args.packet
    text = dump(paper_scene(MOCAP, duration=args.seconds))
    original = parse(text)
    t = np.arange(round(args.seconds * 30) + 1) / 30.0
    everything = extract(original, strippable=False).channels
    reference = character_poses(original, everything, t)
    near = nearness(original, everything, reference, t)
    nearest = min(reference)  # a_...: the characters are named by distance
    lossless, quantized = raw_rates(text, args.seconds)
    print(
        f"paper scene: {len(everything)} channels ({len(extract(original).channels)} streamed, "
        f"the others constant), {args.seconds:g} s at 30 fps; "
        f"raw full-frame rate {lossless:.1f} kbps lossless float64, {quantized:.1f} kbps "
        "quantized (largest 1 s packet)"
    )
    with tempfile.TemporaryDirectory() as folder:  # the scene, for the timing processes
        scene = Path(folder) / "scene.wrl"
        scene.write_text(text, encoding="utf-8")
        methods = args.methods.split(",")
        results = [run_method(m, scene, rates, t, reference, near, args.repeat) for m in methods]
    rows: list[Row] = []
    speeds = {}
    tools = [s.tovrmlx3d_s for _, s in results if s.tovrmlx3d_s is not None]
    tool_s = min(tools) if tools else None
    if tools:
        print(
            f"reference: tovrmlx3d reads the scene and writes it as X3D in "
            f"{min(tools):.2f}-{max(tools):.2f} s (timed after each method's own timings)"
        )
    for method, (mine, speed) in zip(methods, results, strict=True):
        rows += mine
        speeds[method] = speed
        print(f"\n{method}: {speed_line(speed, args.seconds, len(rates))}")
        names = sorted(reference)
        print(
            " rate  largest/budget bits  "
            + "  ".join(f"{n[:1]}: mean/p99/max  +sites mean/max  vv mean/max" for n in names)
        )
        for r in mine:
            cells = "  ".join(
                f"{e['mean']:5.2f}/{e['p99']:5.1f}/{e['max']:5.1f}  "
                f"{e['all_mean']:5.2f}/{e['all_max']:5.1f}  "
                f"{e['vv_mean']:5.2f}/{e['vv_max']:5.1f}"
                for e in (r.errors[n] for n in names)
            )
            over = " OVER" if r.largest_bits > r.budget_bits else ""
            print(f"{r.rate / 1000:4.0f}k  {r.largest_bits:6d}/{r.budget_bits:<6d}{over}  {cells}")
    report_targets(rows, speeds, nearest, args.seconds)
    if plot(rows, nearest, Path(args.plot)):
        print(f"\nrate-distortion curves: {args.plot}")
    if args.json:
        times = {m: vars(s) for m, s in speeds.items()}
        found = {"rows": [vars(r) for r in rows], "speeds": times, "tovrmlx3d_s": tool_s}
        Path(args.json).write_text(json.dumps(found, indent=2))
    return 0


def speed_line(speed: Speed, seconds: float, levels: int) -> str:
    """How fast a method encodes and decodes, as multiples of real time."""
    tool_s = speed.tovrmlx3d_s
    versus = (
        f", {speed.encode_s / tool_s:.2f}x tovrmlx3d's time ({tool_s:.2f} s then)"
        if tool_s is not None
        else ""
    )
    jobs = (
        f"; {seconds / speed.encode_jobs_s:.0f}x ({speed.encode_jobs_s:.2f} s) with "
        f"--jobs {speed.jobs}, split's default here"
        if speed.jobs > 1
        else ""
    )
    each = "/".join(f"{seconds / s:.0f}x" for s in speed.level_encode_s)
    return (
        f"encode {seconds / speed.encode_s:.0f}x real time in one process (all {levels} "
        f"levels, {speed.encode_s:.2f} s{versus}; parsing the VRML text {speed.parse_s:.2f} s "
        f"of it){jobs}; each level alone in one process {each} "
        f"({min(speed.level_encode_s):.2f}-{max(speed.level_encode_s):.2f} s); decode "
        f"{seconds / speed.decode_s:.0f}x real time per level ({speed.decode_s * 1000:.0f} ms)"
    )


def report_targets(rows: list[Row], speeds: dict[str, Speed], nearest: str, seconds: float) -> None:
    """The issue's targets, met or not, with the numbers."""
    over = sum(r.largest_bits > r.budget_bits for r in rows)
    print(f"\ntargets ({nearest} is the nearest character):")
    print(f"  budgets never exceeded: {'met' if over == 0 else f'NOT met ({over} levels over)'}")
    at = {r.method: r for r in rows if r.rate == TARGET_RATE}
    for method in ("rd", "rd-unguarded"):
        if method not in at:
            continue
        e = at[method].errors[nearest]
        ok = e["mean"] <= 1.0 and e["max"] <= 5.0
        print(
            f"  {method} at 10 kbps, nearest joint mean <= 1 cm and max <= 5 cm: mean "
            f"{e['mean']:.2f}, max {e['max']:.2f}: {'met' if ok else 'NOT met'} (with the "
            f"Sites: mean {e['all_mean']:.2f}, max {e['all_max']:.2f}); the max as a visual "
            f"angle, in cm at the character's nearest distance: {e['max_near']:.2f} "
            f"({'within' if e['max_near'] <= 5.0 else 'over'} 5 cm)"
        )
    if "rd" in at and "paper" in at:
        rd, paper = at["rd"].errors[nearest]["mean"], at["paper"].errors[nearest]["mean"]
        print(
            f"  rd mean <= 1/3 of paper's at 10 kbps: {rd:.2f} vs {paper:.2f} "
            f"({rd / paper:.2f}): {'met' if rd <= paper / 3 else 'NOT met'}"
        )
    for method, speed in speeds.items():
        one, default = seconds / speed.encode_s, seconds / speed.encode_jobs_s
        jobs = (
            f", {default:.0f}x with --jobs {speed.jobs} (the default, >= 50x: "
            f"{'met' if default >= 50 else 'NOT met'})"
            if speed.jobs > 1
            else ""
        )
        level = seconds / max(speed.level_encode_s)  # the slowest level
        decode = seconds / speed.decode_s
        print(
            f"  {method}: encode {one:.0f}x in one process at every level at once (>= 50x: "
            f"{'met' if one >= 50 else 'NOT met'}){jobs}, {level:.0f}x a level alone in one "
            f"process (the slowest; >= 50x: {'met' if level >= 50 else 'NOT met'}), decode "
            f"{decode:.0f}x a level (>= 500x: {'met' if decode >= 500 else 'NOT met'})"
        )


if __name__ == "__main__":
    sys.exit(main())
