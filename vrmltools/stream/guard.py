"""``split --rate ... --max-error 5cm``: one character's worst joint error held to a limit.

rd spends a packet's bits where the summed visual error is least, so the character nearest
the viewpoint can still have a bad second: shoulder, elbow and wrist each a little off at
once.  The maximum builds along the chain, and per-channel costs cannot see that
(``docs/shcm.md``).  The guard closes the loop instead.  It culls the stream, then decodes
every level from the packets as written, quantized, as a player would.  It measures the
guarded Humanoid's Joints by forward kinematics at every frame, and finds each packet that
is over the limit at some level.  In each such packet it multiplies that character's rd
weights by ``e^0.5`` (a ``+0.5`` hand correction of their Final Priority) and culls the packet
again, at most :data:`ROUNDS` times.  Every packet still fits its budget (the same
culling).  The packets still over after the last round are named in a warning.

One plan serves every level of a packet, so the packet is culled again for all of them,
but only the levels that were over take the new cull: a level within the limit keeps
the one it had, and the other characters lose nothing there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.anim.diff import animated_fields, world_positions
from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import collect_humanoid, role_of
from vrmltools.model.scene import Node, Scene
from vrmltools.shcm.scene import ScenePriorities
from vrmltools.stream.cull import Importance, RateOptions, cull_stream
from vrmltools.stream.pack import pack, unpack_lenient
from vrmltools.stream.packets import DataPacket, Packet, Stream, channels_from_packets

ROUNDS = 8  # the paper scene: 3 hold the nearest one to 5 cm at 10 kbit/s, 8 not all at 6k
STEP = 0.5  # each round's correction of Final Priority: weights times e^0.5


class GuardError(ValueError):
    """``--max-error`` or ``--guard`` cannot be applied to this scene (a usage mistake)."""


@dataclass(frozen=True, eq=False)
class Guarded:
    """The guarded Humanoid: its node, its Joints' DEF names and its channels' numbers."""

    node: Node
    joints: tuple[str, ...]
    channels: frozenset[int]

    @property
    def name(self) -> str:
        """Its DEF name, else its H-Anim ``name`` (Nancy's Humanoid has only that)."""
        name = self.node.get("name", "")
        return self.node.name or (name if name and isinstance(name, str) else self.node.type)


def guarded_humanoid(
    scene: Scene, channels: Sequence[Channel], ranks: ScenePriorities, name: str | None
) -> Guarded:
    """The Humanoid named ``name`` (a DEF), else the one nearest the viewpoint in the first
    packet; only one with animated Joints can be guarded."""
    found = []
    for node in scene.walk(unique=True):
        if role_of(node.spec) != "Humanoid":
            continue
        parts = [p for p in collect_humanoid(node).parts if p.role == "Joint"]
        roots = {p.node.name for p in parts if p.parent_joint is None}
        mine = [i for i, seat in enumerate(ranks.seats) if seat.anchor in roots]
        joints = tuple(p.node.name for p in parts if p.node.name)
        found.append((node, joints, mine))
    if name is not None:
        found = [f for f in found if f[0].name == name]
        if not found:
            raise GuardError(f"--guard {name}: the scene has no Humanoid of that name")
    found = [f for f in found if f[2] and f[1]]
    if not found:
        where = f"Humanoid {name}" if name else "scene"
        raise GuardError(f"--max-error: the {where} has no animated H-Anim Joints to guard")
    node, joints, mine = min(found, key=lambda f: ranks.distances[0, f[2]].min())
    return Guarded(node, joints, frozenset(channels[i].number for i in mine))


def guarded_cull(
    scene: Scene,
    channels: Sequence[Channel],
    stream: Stream,
    options: RateOptions,
    ranks: ScenePriorities,
    precision: Importance | None,
) -> tuple[list[DataPacket], list[Diagnostic]]:
    """:func:`~vrmltools.stream.cull.cull_stream` of ``stream``'s packets with the guard of
    ``options.max_error`` (the module notes); ``scene`` is the world before stripping,
    ``channels`` its channels as extracted, and ``ranks`` their priorities."""
    assert options.max_error is not None
    if options.method != "rd":
        raise GuardError("--max-error is for --method rd: paper mode is section 3.2 as written")
    packets = [p for p in stream.packets if isinstance(p, DataPacket)]
    rows = {c.number: c for c in stream.channels}
    target = guarded_humanoid(scene, channels, ranks, options.guard)
    corrections = np.zeros(len(packets))

    def weights(i: int) -> dict[int, float]:
        out = ranks.weights(i)
        if corrections[i]:
            scale = float(np.exp(corrections[i]))
            out = {n: w * scale if n in target.channels else w for n, w in out.items()}
        return out

    errors = _PacketErrors(scene, channels, stream, target, options)
    culled = cull_stream(packets, rows, options, weights, precision)
    over = errors.over(culled, options.max_error, range(len(options.rates)))
    for _ in range(ROUNDS):
        again = np.flatnonzero(over.any(axis=0))
        if again.size == 0:
            break
        corrections[again] += STEP
        redone = _cull_some(packets, again, rows, options, weights, precision)
        levels = len(options.rates)
        for n, i in enumerate(again.tolist()):
            for k in np.flatnonzero(over[:, i]).tolist():  # a level within keeps its cull
                culled[i * levels + k] = redone[n * levels + k]
        over = errors.over(culled, options.max_error, np.flatnonzero(over.any(axis=1)).tolist())
    return culled, _warnings(over, target, options, packets)


def _cull_some(
    packets: list[DataPacket],
    which: np.ndarray,
    rows: dict[int, Channel],
    options: RateOptions,
    weights: Importance,
    precision: Importance | None,
) -> list[DataPacket]:
    """:func:`~vrmltools.stream.cull.cull_stream` of the packets ``which`` only (each packet
    is culled on its own), their importances looked up by their places in ``packets``."""
    places = which.tolist()
    return cull_stream(
        [packets[i] for i in places],
        rows,
        options,
        lambda j: weights(places[j]),
        None if precision is None else (lambda j: precision(places[j])),
    )


class _PacketErrors:
    """The guarded Humanoid's largest Joint error in each packet of each level, against the
    original channels, at every frame of ``options.frame_rate``."""

    def __init__(
        self,
        scene: Scene,
        channels: Sequence[Channel],
        stream: Stream,
        target: Guarded,
        options: RateOptions,
    ) -> None:
        self.scene, self.stream, self.target = scene, stream, target
        packets = [p for p in stream.packets if isinstance(p, DataPacket)]
        frames = max(1, round(stream.duration * options.frame_rate))
        starts = np.array([p.time for p in packets])
        self.t = np.union1d(np.linspace(0.0, stream.duration, frames + 1), starts)
        self.starts = np.searchsorted(self.t, starts)  # each packet's first sample, its start
        self.levels = options.levels()
        self.reference = self._positions([c for c in channels if c.number in target.channels])
        self.found = np.zeros((len(self.levels), len(packets)), dtype=bool)

    def _positions(self, channels: list[Channel]) -> np.ndarray:
        animated = animated_fields(self.scene, channels, self.t)
        where = world_positions(self.target.node, animated, self.t.size)
        return np.stack([where[j] for j in self.target.joints if j in where], axis=1)

    def over(self, culled: Sequence[DataPacket], limit: float, levels: Sequence[int]) -> np.ndarray:
        """(levels, packets): whether the packet's largest error at the level is over the
        limit, measured again at ``levels`` (the others' packets have not changed)."""
        mine = [p for p in culled if p.level in levels]
        data = pack(replace(self.stream, packets=list[Packet](mine), levels=self.levels))
        for k in levels:
            decoded = channels_from_packets(unpack_lenient(data, level=k).stream, k)
            own = [c for c in decoded if c.number in self.target.channels and c.keys.size]
            error = np.linalg.norm(self._positions(own) - self.reference, axis=2).max(axis=1)
            self.found[k] = np.maximum.reduceat(error, self.starts) > limit
        return self.found.copy()


def _warnings(
    over: np.ndarray, target: Guarded, options: RateOptions, packets: list[DataPacket]
) -> list[Diagnostic]:
    out = []
    assert options.max_error is not None
    for k, rate in enumerate(options.rates):
        bad = np.flatnonzero(over[k])
        if bad.size:
            times = ", ".join(f"{packets[i].time:g}" for i in bad[:5].tolist())
            more = f" and {bad.size - 5} more" if bad.size > 5 else ""
            out.append(
                Diagnostic(
                    "S105",
                    f"--max-error {options.max_error * 100:g} cm: {target.name}'s Joints stay "
                    f"over it at {rate:g} bit/s (level {k}) in {bad.size} packet(s), at "
                    f"{times} s{more}",
                )
            )
    return out
