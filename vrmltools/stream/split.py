"""Split a world into its Structural Data (``.wrl``) and its stream (``.vas``), section 2.3.

``split_scene`` is the plain pipeline ``Scene --extract--> [Channel] --packetize-->
[Packet]``; it strips the streamed Interpolators and their ROUTEs from the scene (DEF names
of the targets are kept, so decode can authenticate the channels).  Only :func:`split_file`
touches files.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.anim.channels import Channel, extract
from vrmltools.anim.interpolate import resample
from vrmltools.collector import collector_paused
from vrmltools.errors import Diagnostic, Location, StreamError
from vrmltools.io import write_files
from vrmltools.model.scene import Node, ProtoDeclaration, Scene, walk_statements
from vrmltools.shcm.priority import PriorityRule
from vrmltools.shcm.scene import find_viewpoint, scene_priorities
from vrmltools.stream.cull import RateError, RateOptions, cull_stream
from vrmltools.stream.guard import guarded_cull
from vrmltools.stream.pack import pack
from vrmltools.stream.packets import MAX_FRAMES, Stream, packetize, stream_duration, table_row
from vrmltools.syntax.reader import load
from vrmltools.writers.vrml97 import dump

SUFFIXES = (".gz", ".wrz", ".wrl", ".vrml", ".x3d", ".x3dz")  # stripped in this order


@dataclass
class SplitResult:
    structure: Scene
    stream: Stream
    diagnostics: list[Diagnostic]


def stem(path: str) -> str:
    """The input's name without its ``SUFFIXES`` (``a.wrl.gz`` -> ``a``, ``b.x3d`` -> ``b``)."""
    name = os.path.basename(path)
    for suffix in SUFFIXES:
        if name.lower().endswith(suffix) and len(name) > len(suffix):
            name = name[: -len(suffix)]
    return name


LONG_STREAM_S = 600.0  # a longer default stream is said: it takes long, and is rarely meant


@collector_paused
def split_scene(
    scene: Scene,
    *,
    packet: float = 1.0,
    fps: float | None = None,
    duration: float | None = None,
    rates: RateOptions | None = None,
    rules: Sequence[PriorityRule] = (),
    viewpoint: str | None = None,
) -> SplitResult:
    """Channels of ``scene`` as a stream; ``scene`` becomes the structure (streamed
    Interpolators and their ROUTEs removed).  Without ``rates`` the stream has one level,
    0, lossless; with them, level ``k`` is ``rates.rates[k]`` culled by SHCM (priorities
    from ``rules`` and the ``viewpoint``; rd guarded as ``rates`` says, by default the
    nearest Humanoid within 5 cm, :mod:`vrmltools.stream.guard`) and there is no lossless
    level."""
    found = extract(scene)
    channels: list[Channel] = found.channels
    if fps is not None:
        for channel in channels:
            if channel.timing.cycle_interval * fps > MAX_FRAMES:
                raise StreamError(
                    f"--fps {fps:g} gives channel {channel.number} more than {MAX_FRAMES} "
                    "frames a cycle",
                    code="S104",
                )
        channels = [resample(c, fps) for c in channels]
    length = stream_duration(channels) if duration is None else duration
    diagnostics = list(found.diagnostics)
    if duration is None and length > LONG_STREAM_S:
        longest = max(channels, key=lambda c: c.timing.cycle_interval)
        diagnostics.append(
            Diagnostic(
                "S106",
                f"the stream lasts {length:g} s, the cycle of channel {longest.number} "
                f"({longest.interpolator}): {math.ceil(length / packet)} packets; "
                "--duration S streams less",
            )
        )
    for channel in channels:
        if channel.timing.cycle_interval > length:
            diagnostics.append(
                Diagnostic(
                    "S102",
                    f"channel {channel.number} ({channel.interpolator}) has a "
                    f"{channel.timing.cycle_interval} s cycle, cut at the stream's {length} s",
                )
            )
    packets = packetize(channels, length, packet)
    stream = Stream([table_row(c) for c in channels], list(packets), length, packet)
    if not channels:
        what = "the stream is empty" if rates is None else "every level is empty"
        diagnostics.append(Diagnostic("S107", f"the world has no animation to stream: {what}"))
        if rates is not None:  # nothing to cull: each level is empty, which fits any budget
            find_viewpoint(scene, viewpoint)  # a --viewpoint naming nothing is still refused
            stream.packets, stream.levels = [], rates.levels()
    elif rates is not None:
        bounds = np.array([p.time for p in packets] + [length])
        ranks = scene_priorities(scene, channels, bounds, rules, viewpoint)
        diagnostics.extend(ranks.warnings)
        importance = ranks.priorities if rates.method == "paper" else ranks.weights
        rows = {c.number: c for c in stream.channels}
        precision = ranks.weights if rates.adaptive else None
        try:
            if not rates.guarded():
                stream.packets = list(cull_stream(packets, rows, rates, importance, precision))
            else:
                culled, missed = guarded_cull(scene, channels, stream, rates, ranks, precision)
                stream.packets = list(culled)
                diagnostics.extend(missed)
        except RateError as error:
            if not 0 < length < packet:  # (a 0 s stream's error says so itself)
                raise
            # a stream shorter than a packet is one packet as short: say why it is
            why = (
                "its longest cycle; --duration S streams longer"
                if duration is None
                else "--duration"
            )
            raise RateError(
                f"{error}: the stream lasts {length:g} s ({why}), and so does its one packet"
            ) from None
        stream.levels = rates.levels()
    strip(scene, {id(n) for n in found.streamed}, {id(r) for r in found.routes})
    return SplitResult(scene, stream, diagnostics)


def strip(scene: Scene, nodes: set[int], routes: set[int]) -> None:
    """Remove the given nodes and ROUTEs (by id) wherever the scene holds them."""
    gone = nodes | routes
    # one walk, each node entered once (unique): a USE'd subtree holds no PROTO the first
    # visit missed, and a removed node (held in one place) holds nothing to strip
    walked = list(walk_statements(scene.statements, protos=True, unique=True))
    protos = [s for s in walked if isinstance(s, ProtoDeclaration)]
    for statements in [scene.statements, *(p.body for p in protos)]:
        statements[:] = [s for s in statements if id(s) not in gone]
    for statement in walked:
        if isinstance(statement, Node) and id(statement) not in gone:
            _strip_node(statement, gone)
    _drop_names(scene.defs, nodes)
    for p in protos:
        _drop_names(p.defs, nodes)


def _strip_node(node: Node, gone: set[int]) -> None:
    node.statements[:] = [s for s in node.statements if id(s) not in gone]
    for name, value in node.fields.items():
        if isinstance(value, list) and any(id(v) in gone for v in value):
            node.fields[name] = [v for v in value if id(v) not in gone]


def _drop_names(defs: dict[str, Node], nodes: set[int]) -> None:
    for name in [n for n, node in defs.items() if id(node) in nodes]:
        del defs[name]


def split_file(
    path: str,
    outdir: str,
    *,
    packet: float = 1.0,
    fps: float | None = None,
    duration: float | None = None,
    rates: RateOptions | None = None,
    rules: Sequence[PriorityRule] = (),
    viewpoint: str | None = None,
) -> tuple[str, str, list[Diagnostic]]:
    """Read ``path``, write ``OUTDIR/<stem>.wrl`` and ``OUTDIR/<stem>.vas`` (atomically, as a
    pair: a failure leaves neither new)."""
    scene = load(path)
    try:
        result = split_scene(
            scene,
            packet=packet,
            fps=fps,
            duration=duration,
            rates=rates,
            rules=rules,
            viewpoint=viewpoint,
        )
    except StreamError as error:
        if error.location is not None:
            raise
        first = error.first  # a limit of the whole stream: said of the input file
        raise StreamError(first.message, Location(path), code=first.code) from None
    base = os.path.join(outdir, stem(path))
    data = pack(result.stream)
    write_files([(base + ".wrl", dump(result.structure).encode("utf-8")), (base + ".vas", data)])
    return base + ".wrl", base + ".vas", scene.diagnostics + result.diagnostics
