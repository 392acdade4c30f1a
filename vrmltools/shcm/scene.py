"""Priorities and weights of a real scene's channels, per packet (the glue between a
:class:`~vrmltools.model.scene.Scene` and the per-packet culling methods).

Where each channel sits (``docs/shcm.md``, "Priorities of a scene"):

* a channel on an H-Anim Joint belongs to its Humanoid: depth from the joint's ``name``
  (:func:`~vrmltools.shcm.priority.joint_depths`), chain length from the rest-pose joint
  centres, distance from the viewpoint to the Humanoid's root joint;
* a channel in a PROTO body is at depth 0, at the distance of the PROTO's nearest
  instance (every instance plays it), else 1 m;
* any other channel is at depth 0 of its own hierarchy, at the distance of its object
  (a Transform-like node), else of its nearest named ancestor, else 1 m;
* the viewpoint is ``--viewpoint DEF`` or the first Viewpoint of the file (the bound one
  at start), its ``position`` as streamed when a channel drives it; without any
  Viewpoint, the VRML default eye at (0, 0, 10).

Distances are sampled at each packet's start, middle and end, and a packet uses the
nearest (as :func:`~vrmltools.shcm.priority.packet_distance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.anim.diff import animated_fields, node_origins, world_positions
from vrmltools.anim.interpolate import sample_channel
from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import collect_humanoid, role_of
from vrmltools.model.scene import Node, ProtoDeclaration, Scene
from vrmltools.shcm.priority import (
    ChannelPlace,
    PriorityRule,
    apply_priority_rules,
    chain_lengths,
    global_priority,
    joint_depths,
    local_priority,
    rd_weight,
)

APPEARANCE_M = {"color": 0.05, "scalar": 0.05}  # rd: what a full-scale change of a
# colour or a scalar (intensity, transparency) counts as, in metres of motion: it moves no
# geometry, so its error is not a displacement (without this a 0.1 colour error weighed
# as much as 10 cm of a hand)
DEFAULT_EYE = (0.0, 0.0, 10.0)  # ISO/IEC 14772-1, 6.53 Viewpoint: the default position
UNPLACED_M = 1.0  # distance of a channel whose object has no position


class ViewpointError(ValueError):
    """``--viewpoint DEF`` names no Viewpoint (a usage mistake)."""


@dataclass(frozen=True)
class _Seat:
    """One channel's fixed facts: names, depth, chain and where its position comes from."""

    names: tuple[str, ...]
    depth: int
    chain: float | None
    anchor: str | None  # DEF name whose world position is the channel's
    proto: str | None = None  # or: the PROTO whose body holds it, placed at its instances


@dataclass
class ScenePriorities:
    """Per channel and per packet: the distance, Final Priority (hand corrections applied)
    and rate-distortion weight."""

    numbers: list[int]
    places: list[ChannelPlace]  # at the stream's start (what `vrmltools priorities` shows)
    distances: np.ndarray  # (packets, channels), metres
    kinds: list[str]
    types: list[str]  # the channel types (position, color...)
    seats: list[_Seat]
    rules: Sequence[PriorityRule]
    warnings: list[Diagnostic]

    _local: list[float] = field(init=False, repr=False, compare=False)  # each channel's LP
    _fps: dict[int, tuple[dict[int, float], dict[int, float]]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _weights: dict[int, dict[int, float]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        self._local = [local_priority(s.depth) for s in self.seats]

    def _fp(self, packet: int) -> tuple[dict[int, float], dict[int, float]]:
        """Per channel FP before and after the rules in ``packet`` (made once a packet,
        like its weights: culling asks for them twice, for the quantizers and the greedy)."""
        if packet not in self._fps:
            gp: dict[float, float] = {}  # a Humanoid's channels share its distance
            raw = {}
            distances = self.distances[packet].tolist()
            for n, lp, d in zip(self.numbers, self._local, distances, strict=True):
                if d not in gp:
                    gp[d] = global_priority(d)
                raw[n] = lp + gp[d]
            names = {n: s.names for n, s in zip(self.numbers, self.seats, strict=True)}
            fixed, _ = apply_priority_rules(raw, names, self.rules)
            self._fps[packet] = raw, fixed
        return self._fps[packet]

    def priorities(self, packet: int) -> dict[int, float]:
        """FP of every channel in packet ``packet`` (paper mode)."""
        return dict(self._fp(packet)[1])

    def weights(self, packet: int) -> dict[int, float]:
        """rd weight of every channel in packet ``packet``; a hand correction of ``+x`` to FP
        multiplies the weight by ``e^x`` (FP is the log of the same visual angle)."""
        if packet not in self._weights:
            raw, fixed = self._fp(packet)
            out = {}
            distances = self.distances[packet].tolist()
            for i, (n, s) in enumerate(zip(self.numbers, self.seats, strict=True)):
                w = rd_weight(self.kinds[i], distances[i], s.chain, self._local[i])
                out[n] = w * APPEARANCE_M.get(self.types[i], 1.0) * math.exp(fixed[n] - raw[n])
            self._weights[packet] = out
        return dict(self._weights[packet])


def scene_priorities(
    scene: Scene,
    channels: Sequence[Channel],
    bounds: np.ndarray,
    rules: Sequence[PriorityRule] = (),
    viewpoint: str | None = None,
) -> ScenePriorities:
    """Priorities of ``channels`` (extracted from ``scene``, before it is stripped) in the
    packets between ``bounds`` (packet count + 1 times)."""
    t = _sample_times(bounds)
    animated = animated_fields(scene, channels, t)
    positions: dict[str, np.ndarray] = {}
    for root in scene.nodes:
        for name, at in world_positions(root, animated, t.size).items():
            positions.setdefault(name, at)
    eye = eye_positions(scene, channels, t, viewpoint)
    seats = _seats(scene, channels, positions)
    instances = _instance_origins(scene, {s.proto for s in seats if s.proto}, animated, t.size)
    distances = np.empty((bounds.size - 1, len(channels)))
    shared: dict[tuple[str | None, str | None], np.ndarray] = {}  # a Humanoid's joints
    # share its root's, a PROTO body's channels its instances'
    for i, seat in enumerate(seats):
        key = (seat.anchor, seat.proto)
        if key not in shared:
            if seat.proto in instances:
                near = [_packet_distances(eye, at, bounds.size - 1) for at in instances[seat.proto]]
                shared[key] = np.min(near, axis=0)
            else:
                where = positions.get(seat.anchor) if seat.anchor else None
                shared[key] = _packet_distances(eye, where, bounds.size - 1)
        distances[:, i] = shared[key]
    numbers = [c.number for c in channels]
    places = [
        ChannelPlace(n, s.names, s.depth, float(distances[0, i]) if len(bounds) > 1 else 1.0)
        for i, (n, s) in enumerate(zip(numbers, seats, strict=True))
    ]
    _, warnings = apply_priority_rules(
        {n: 0.0 for n in numbers}, {n: s.names for n, s in zip(numbers, seats, strict=True)}, rules
    )
    kinds = ["rotation" if c.is_rotation else "vector" for c in channels]
    types = [c.type for c in channels]
    return ScenePriorities(numbers, places, distances, kinds, types, seats, rules, warnings)


def _instance_origins(
    scene: Scene, protos: set[str], animated: dict[tuple[int, str], np.ndarray], n: int
) -> dict[str, list[np.ndarray]]:
    """PROTO name -> where each of its instances in the scene graph puts its body, (n, 3)
    each (:func:`~vrmltools.anim.diff.node_origins`); PROTOs without one are left out."""
    if not protos:
        return {}
    mine = {
        id(node): node.type
        for node in scene.walk(unique=True)
        if node.type in protos
        and node.spec is not None
        and isinstance(node.spec.declaration, ProtoDeclaration)
    }
    out: dict[str, list[np.ndarray]] = {}
    for root in scene.nodes:
        for key, at in node_origins(root, animated, n, set(mine)).items():
            out.setdefault(mine[key], []).append(at)
    return out


def _packet_distances(eye: np.ndarray, where: np.ndarray | None, packets: int) -> np.ndarray:
    """Per packet, the nearest ``where`` comes to the eye (:data:`UNPLACED_M` if nowhere)."""
    if where is None:
        return np.full(packets, UNPLACED_M)
    # packet_distance of each packet's samples 2p .. 2p + 2, every sample's distance once
    at = np.linalg.norm(np.asarray(where, dtype=np.float64) - eye, axis=1)
    ends = 2 * packets + 1
    return np.minimum(np.minimum(at[0 : ends - 2 : 2], at[1 : ends - 1 : 2]), at[2:ends:2])


def _sample_times(bounds: np.ndarray) -> np.ndarray:
    """Each packet's start and middle, and the last end: packet p is samples 2p .. 2p + 2."""
    mids = (bounds[:-1] + bounds[1:]) / 2
    out = np.empty(2 * (bounds.size - 1) + 1)
    out[0::2], out[1::2] = bounds, mids
    return out


def find_viewpoint(scene: Scene, viewpoint: str | None) -> Node | None:
    """``--viewpoint DEF`` (a usage mistake when it is not a Viewpoint), else the first."""
    if viewpoint is not None:
        node = scene.defs.get(viewpoint)
        if node is None or node.type != "Viewpoint":
            raise ViewpointError(
                f"--viewpoint {viewpoint}: the scene has no Viewpoint of that name"
            )
        return node
    return next((n for n in scene.walk(unique=True) if n.type == "Viewpoint"), None)


def eye_positions(
    scene: Scene, channels: Sequence[Channel], t: np.ndarray, viewpoint: str | None = None
) -> np.ndarray:
    """Where the viewpoint priorities are seen from is at times ``t`` (n, 3): ``--viewpoint
    DEF`` or the first Viewpoint, its ``position`` as a channel drives it, else the VRML
    default eye."""
    node = find_viewpoint(scene, viewpoint)
    if node is None:
        return np.broadcast_to(np.array(DEFAULT_EYE), (t.size, 3))
    for channel in channels:
        if (
            not channel.scope
            and scene.defs.get(channel.object) is node
            and channel.field == "position"
        ):
            return sample_channel(channel, t)
    return np.broadcast_to(np.asarray(node.get("position", (0, 0, 10)), float), (t.size, 3))


def _seats(
    scene: Scene, channels: Sequence[Channel], positions: dict[str, np.ndarray]
) -> list[_Seat]:
    joints: dict[int, tuple[str, int, float, str | None]] = {}  # node id -> facts
    bodies = [n for n in scene.walk(unique=True) if role_of(n.spec) == "Humanoid"]
    for humanoid in (collect_humanoid(n) for n in bodies):
        parts = [p for p in humanoid.parts if p.role == "Joint"]
        label = {id(p.node): p.name or p.node.name or "" for p in parts}
        parents = {
            label[id(p.node)]: (label[id(p.parent_joint.node)] if p.parent_joint else "")
            for p in parts
        }
        rest = {p.node.name: positions[p.node.name][0] for p in parts if p.node.name in positions}
        centers = {label[id(p.node)]: rest[p.node.name] for p in parts if p.node.name in rest}
        depths, chains = joint_depths(parents), chain_lengths(parents, centers)
        root = next((p.node.name for p in parts if p.parent_joint is None), None)
        for p in parts:
            name = label[id(p.node)]
            joints[id(p.node)] = (name, depths.get(name, 0), chains.get(name, 0.02), root)
    out = []
    for channel in channels:
        target = scene.defs.get(channel.object) if not channel.scope else None
        names = [  # the first is what the table shows
            f"{channel.object}.{channel.field}",
            channel.object,
            f"{channel.parent}/{channel.object}" if channel.parent else channel.object,
            channel.interpolator,
        ]
        facts = joints.get(id(target)) if target is not None else None
        if facts is not None:
            joint, depth, chain, root = facts
            names.append(joint)
            out.append(_Seat(tuple(names), depth, chain if channel.is_rotation else None, root))
            continue
        if channel.scope:  # in a PROTO body: every instance shares it
            out.append(_Seat(tuple(names), 0, None, None, channel.scope))
            continue
        anchor = next((n for n in (channel.object, channel.parent) if n in positions), None)
        out.append(_Seat(tuple(names), 0, None, anchor))
    return out
