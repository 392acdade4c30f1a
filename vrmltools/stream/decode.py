"""Decode: rebuild one Interpolator per channel and merge it into the structure (section 2.5).

Each channel is authenticated first: its object (the target's DEF name) must be in the
structure, take the channel's eventIn, and have the same parent object.  Channels that fail
are reported and left out; the others are merged, driven by the TimeSensor of the structure
with the channel's name, or by a new one with the channel's timing when there is none.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vrmltools.anim.channels import Channel, parent_names, scopes, target_mismatch
from vrmltools.errors import Diagnostic, Location, StreamError
from vrmltools.model.scene import Node, Route, Scene, Statement
from vrmltools.spec.nodes import BUILTIN_NODES
from vrmltools.stream.pack import Reader, unpack_header, unpack_lenient
from vrmltools.stream.packets import Level, channels_from_packets


@dataclass
class _Scope:
    statements: list[Statement]
    defs: dict[str, Node]
    parents: dict[int, str]
    added: list[Statement] = field(default_factory=list)


def authenticate(channel: Channel, scope: _Scope) -> str | None:
    """Why the channel does not match the structure, or None."""
    target = scope.defs.get(channel.object)
    if target is None:
        return f"object {channel.object!r} is not in the structure"
    routes = channel.routes
    mismatch = target_mismatch(
        channel.kind, target, channel.object, routes.value_out, routes.value_in
    )
    if mismatch is not None:
        return mismatch
    parent = scope.parents.get(id(target), "")
    if parent != channel.parent:
        return f"{channel.object}'s parent is {parent!r}, the stream says {channel.parent!r}"
    return None


def merge(scene: Scene, channels: list[Channel]) -> list[Diagnostic]:
    """Add the channels' Interpolators, TimeSensors and ROUTEs to ``scene`` (in place)."""
    found = {name: _Scope(st, defs, parent_names(st)) for name, st, defs in scopes(scene)}
    diagnostics: list[Diagnostic] = []
    built: dict[tuple[str, str], list[Node]] = {}  # an Interpolator's rebuilt nodes
    for channel in channels:
        scope = found.get(channel.scope)
        reason = (
            f"PROTO {channel.scope} is not in the structure"
            if scope is None
            else authenticate(channel, scope)
        )
        if scope is None or reason is not None:
            diagnostics.append(
                Diagnostic("S103", f"channel {channel.number} ({channel.interpolator}): {reason}")
            )
            continue
        key = (channel.scope, channel.interpolator)
        if key not in built and channel.interpolator in scope.defs:
            diagnostics.append(
                Diagnostic(
                    "S103",
                    f"channel {channel.number} ({channel.interpolator}): the structure "
                    f"already has a node {channel.interpolator} (not a stripped structure?)",
                )
            )
            continue
        # The channels of one Interpolator routed to several targets share it while their
        # keys agree (always, losslessly); a rate level may cull them apart.
        mine = built.setdefault(key, [])
        node = next((n for n in mine if _same_keys(n, channel)), None)
        if node is None:
            node = _interpolator(channel, scope)
            mine.append(node)
        _route(scope, node, channel)
    for scope in found.values():
        nodes = [s for s in scope.added if isinstance(s, Node)]
        routes = [s for s in scope.added if isinstance(s, Route)]
        scope.statements.extend([*nodes, *routes])
    return diagnostics


def _same_keys(node: Node, channel: Channel) -> bool:
    key, value = node.fields["key"], np.asarray(node.fields["keyValue"])
    return np.array_equal(key, channel.keys) and np.array_equal(value, channel.key_value)


def _unique(name: str, defs: dict[str, Node]) -> str:
    candidate, n = name, 1
    while candidate in defs:
        candidate, n = f"{name}_{n}", n + 1
    return candidate


def _interpolator(channel: Channel, scope: _Scope) -> Node:
    node = Node(
        channel.kind,
        {"key": channel.keys.copy(), "keyValue": channel.key_value},
        _unique(channel.interpolator, scope.defs),
        spec=BUILTIN_NODES[channel.kind],
    )
    assert node.name is not None
    scope.defs[node.name] = node
    scope.added.append(node)
    clock = _time_sensor(channel, scope)
    assert clock.name is not None
    scope.added.append(
        Route(
            clock.name,
            channel.routes.clock_out,
            node.name,
            channel.routes.clock_in,
            source_node=clock,
            target_node=node,
        )
    )
    return node


def _time_sensor(channel: Channel, scope: _Scope) -> Node:
    found = scope.defs.get(channel.time_sensor)
    if found is not None and found.type == "TimeSensor":
        return found
    t = channel.timing
    node = Node(
        "TimeSensor",
        {
            "cycleInterval": t.cycle_interval,
            "loop": t.loop,
            "startTime": t.start_time,
            "stopTime": t.stop_time,
            "enabled": t.enabled,
        },
        _unique(channel.time_sensor or "Clock", scope.defs),
        spec=BUILTIN_NODES["TimeSensor"],
    )
    assert node.name is not None
    scope.defs[node.name] = node
    scope.added.append(node)
    return node


def _route(scope: _Scope, node: Node, channel: Channel) -> None:
    assert node.name is not None
    scope.added.append(
        Route(
            node.name,
            channel.routes.value_out,
            channel.object,
            channel.routes.value_in,
            source_node=node,
            target_node=scope.defs[channel.object],
        )
    )


class LevelError(ValueError):
    """The requested bit-rate level is not in the stream (a usage mistake)."""


@dataclass
class Decoded:
    scene: Scene
    diagnostics: list[Diagnostic]
    errors: list[StreamError]


def level_for_bandwidth(levels: list[Level], bandwidth: float) -> int:
    """The level of the highest rate not above ``bandwidth`` bits a second."""
    rated = [lv for lv in levels if lv.lossy and lv.parameter > 0]
    fitting = [lv for lv in rated if lv.parameter <= bandwidth]
    if not rated:
        raise LevelError("the stream has no rate levels (split it with --rate)")
    if not fitting:
        lowest = min(lv.parameter for lv in rated)
        raise LevelError(f"no level fits {bandwidth:g} bit/s (the lowest rate is {lowest:g})")
    return max(fitting, key=lambda lv: (lv.parameter, -lv.level)).level


def decode_scene(
    structure: Scene,
    data: bytes,
    name: str | None = None,
    level: int | None = None,
    bandwidth: float | None = None,
) -> Decoded:
    """Merge the stream in ``data`` into ``structure`` at ``level`` (default 0) or at the
    level ``bandwidth`` picks; intact packets decode even when others are corrupt (the
    faults are returned)."""
    header = unpack_header(Reader(data, name))
    levels = {lv.level for lv in header.levels}
    if bandwidth is not None:
        level = level_for_bandwidth(header.levels, bandwidth)
    level = 0 if level is None else level
    unpacked = unpack_lenient(data, name, level if level in levels else None)
    if level not in levels:
        raise LevelError(f"the stream has no level {level} (it has {sorted(levels)})")
    try:
        channels = channels_from_packets(unpacked.stream, level)
    except StreamError as error:  # the file is where the fault is
        first = error.first
        raise StreamError(first.message, Location(name), code=first.code) from None
    diagnostics = unpacked.warnings + merge(structure, channels)
    return Decoded(structure, diagnostics, unpacked.errors)
