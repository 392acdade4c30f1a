"""Animation channels from the ROUTE graph (the paper's section 2.2 channel table).

A channel is one Interpolator driving one target field: ``TimeSensor.fraction_changed ->
I.set_fraction`` and ``I.value_changed -> target.set_field`` (ISO/IEC 14772-1, 4.10 and
6.50).  One Interpolator feeding N targets gives N channels that share its keys.  Each
scope is followed on its own: the file, and every PROTO body (its own DEF namespace).
Interpolators that cannot be streamed exactly (no TimeSensor, a Script or sensor driving
them, IS-connected keys, keys out of order...) stay in the structure and are reported.  An
Interpolator whose keyValues are all equal stays too, silently: its output never changes,
so it is Structural Data, sent once with the structure and exact at every rate, where a
stream would carry it in every packet.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from vrmltools.errors import Diagnostic
from vrmltools.model.scene import (
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    Statement,
    walk_nodes,
    walk_statements,
)
from vrmltools.spec.nodes import BUILTIN_NODES

# Interpolator node type -> (keyValue width per point, points per key vary?)
KINDS: dict[str, int] = {
    "PositionInterpolator": 3,
    "OrientationInterpolator": 4,
    "ScalarInterpolator": 1,
    "ColorInterpolator": 3,
    "CoordinateInterpolator": 3,
    "NormalInterpolator": 3,
}
MULTI_POINT = frozenset({"CoordinateInterpolator", "NormalInterpolator"})
MIN_CYCLE_S = 1e-6  # a shorter cycleInterval is no animation a player can show; the stream
# format refuses it too (S114), so such a channel stays in the structure
ROTATION_KINDS = frozenset({"OrientationInterpolator"})

# The channel type of the paper's table, from the interpolator kind and the target field.
_TYPE_BY_FIELD = {
    "translation": "position",
    "position": "position",
    "scale": "scale",
    "rotation": "rotation",
    "scaleOrientation": "rotation",
    "orientation": "rotation",
    "center": "center",
}
_TYPE_BY_KIND = {
    "ScalarInterpolator": "scalar",
    "ColorInterpolator": "color",
    "CoordinateInterpolator": "coordinates",
    "NormalInterpolator": "normals",
}
HUMANOID = "Humanoid"


@dataclass(frozen=True)
class Timing:
    """The driving TimeSensor's timing (ISO/IEC 14772-1, 6.50)."""

    cycle_interval: float = 1.0
    loop: bool = False
    start_time: float = 0.0
    stop_time: float = 0.0
    enabled: bool = True


@dataclass(frozen=True)
class RouteNames:
    """The four event names of a channel's two ROUTEs, as written (aliases kept)."""

    clock_out: str = "fraction_changed"
    clock_in: str = "set_fraction"
    value_out: str = "value_changed"
    value_in: str = "set_value"


@dataclass(eq=False)
class Channel:
    """One animated field: what the channel table says plus the keys of one cycle.

    ``keys`` (K,) are the interpolator's key fractions, ``values`` (K, width) its keyValue
    (``width`` = points x components for Coordinate/NormalInterpolator); ``cycles`` (K,)
    says which loop cycle each key belongs to (all 0 for an extracted channel).
    """

    number: int
    type: str
    kind: str
    object: str
    parent: str
    field: str
    interpolator: str
    time_sensor: str
    timing: Timing
    keys: np.ndarray
    values: np.ndarray
    scope: str = ""  # "" for the file, else the PROTO name whose body holds it
    routes: RouteNames = dataclasses.field(default_factory=RouteNames)

    @property
    def width(self) -> int:
        return int(self.values.shape[1])

    @property
    def points(self) -> int:
        """Points per key (1 except for Coordinate/NormalInterpolator)."""
        return self.width // KINDS[self.kind]

    @property
    def is_rotation(self) -> bool:
        return self.kind in ROTATION_KINDS

    @property
    def key_value(self) -> np.ndarray:
        """``values`` in the interpolator's own keyValue shape."""
        if self.kind == "ScalarInterpolator":
            return self.values[:, 0].copy()
        return self.values.reshape(-1, KINDS[self.kind]).copy()

    @property
    def ident(self) -> tuple[str, str, str, str]:
        """What matches a channel across worlds: scope, interpolator, object, field."""
        return (self.scope, self.interpolator, self.object, self.field)


@dataclass
class Extraction:
    """The channels of a scene, the nodes and ROUTEs a split removes, and what stays
    (``constant``: the Interpolators a split keeps because their value never changes;
    ``refused``: the routed ones that are no channel, each with the reason)."""

    channels: list[Channel]
    streamed: list[Node]
    routes: list[Route]
    refused: list[tuple[Node, str]] = dataclasses.field(default_factory=list)
    constant: list[Node] = dataclasses.field(default_factory=list)

    @property
    def diagnostics(self) -> list[Diagnostic]:
        """The refusals as a split reports them: those Interpolators stay in the structure."""
        return refusal_notes(self.refused, "stays in the structure")


NO_KEYS = "it has no keys"  # what a rate level decodes a channel dropped in every packet to


def refusal_notes(refused: list[tuple[Node, str]], outcome: str) -> list[Diagnostic]:
    """An S101 warning for each refused Interpolator: ``Type NAME <outcome>: <reason>``."""
    return [
        Diagnostic("S101", f"{node.type} {node.name or ''} {outcome}: {reason}", node.location)
        for node, reason in refused
    ]


def channel_type(kind: str, target_field: str, target: Node) -> str:
    if kind in _TYPE_BY_KIND:
        return _TYPE_BY_KIND[kind]
    if target.type == "Viewpoint":
        return "viewpoint"
    return _TYPE_BY_FIELD.get(target_field, "rotation" if kind in ROTATION_KINDS else "vector")


def field_name(event_in: str, target: Node) -> str:
    """The field an eventIn sets: ``set_translation`` -> ``translation`` for exposedFields."""
    spec = target.spec.event_in(event_in) if target.spec is not None else None
    if spec is not None:
        return spec.name
    return event_in[4:] if event_in.startswith("set_") else event_in


def scopes(scene: Scene) -> Iterator[tuple[str, list[Statement], dict[str, Node]]]:
    """(scope name, statements, DEF names): the file, then each PROTO body."""
    yield "", scene.statements, scene.defs
    # each node entered once: a USE'd subtree holds no PROTO the first visit missed
    for statement in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(statement, ProtoDeclaration):
            yield statement.name, statement.body, statement.defs


def parent_names(statements: list[Statement]) -> dict[int, str]:
    """Node id -> nearest named ancestor's DEF name (the Humanoid's for H-Anim joints)."""
    out: dict[int, str] = {}

    def visit(node: Node, parent: str, humanoid: str | None) -> None:
        if id(node) in out:
            return
        out[id(node)] = humanoid if humanoid is not None else parent
        inner = node.name or parent
        if node.type == HUMANOID:
            humanoid = node.name or ""
        for child in node.child_nodes():
            visit(child, inner, humanoid)
        for statement in node.statements:
            if isinstance(statement, Node):
                visit(statement, inner, humanoid)

    for statement in statements:
        if isinstance(statement, Node):
            visit(statement, "", None)
    return out


def references(statements: list[Statement]) -> dict[int, int]:
    """Node id -> how many places hold it (its DEF plus each USE)."""
    out: dict[int, int] = {}
    holders: list[Node] = list(walk_nodes(statements, protos=False, unique=True))
    held = [s for s in statements if isinstance(s, Node)]
    for node in holders:
        held.extend(node.child_nodes())
        held.extend(s for s in node.statements if isinstance(s, Node))
    for node in held:
        out[id(node)] = out.get(id(node), 0) + 1
    return out


def extract(scene: Scene, *, strippable: bool = True) -> Extraction:
    """Every streamable channel of the scene, numbered from 0 in document order.  With
    ``strippable`` (a split) not those whose Interpolator cannot leave the structure
    without changing it (:class:`_Places`) nor those whose Interpolator is constant; without
    (a diff), every one that is animated."""
    result = Extraction([], [], [])
    for scope, statements, _defs in scopes(scene):
        _extract_scope(scope, statements, result, strippable)
    for number, channel in enumerate(result.channels):
        channel.number = number
    return result


def _extract_scope(
    scope: str, statements: list[Statement], result: Extraction, strippable: bool
) -> None:
    # each node entered once: a ROUTE in a USE'd node's body is one ROUTE, not one a USE
    walked = list(walk_statements(statements, protos=False, unique=True))
    routes = [s for s in walked if isinstance(s, Route)]
    occurrences = references(statements)
    parents = parent_names(statements)
    places = _Places.of(scope, statements, walked) if strippable else None
    incoming: dict[int, list[Route]] = {}
    outgoing: dict[int, list[Route]] = {}
    for route in routes:
        if route.target_node is not None:
            incoming.setdefault(id(route.target_node), []).append(route)
        if route.source_node is not None:
            outgoing.setdefault(id(route.source_node), []).append(route)
    verdicts: list[tuple[Node, str | None]] = []  # each Interpolator, why it stays or None
    for node in walked:
        if not isinstance(node, Node) or node.type not in KINDS:
            continue
        ins, outs = incoming.get(id(node), []), outgoing.get(id(node), [])
        reason = _refusal(node, ins, outs, occurrences.get(id(node), 0))
        if reason is None and places is not None:
            reason = _place_refusal(node, [*ins, *outs], places)
        verdicts.append((node, reason))
    if strippable:
        verdicts = _fan_in_refusals(verdicts, routes, outgoing)
    for node, reason in verdicts:
        ins, outs = incoming.get(id(node), []), outgoing.get(id(node), [])
        if reason is not None:
            if outs or ins:
                result.refused.append((node, reason))
            continue
        if strippable and _constant(node):
            result.constant.append(node)
            continue
        clock = ins[0]
        assert clock.source_node is not None
        for route in outs:
            assert route.target_node is not None
            result.channels.append(_channel(scope, node, clock, route, parents))
        result.streamed.append(node)
        result.routes.extend([clock, *outs])


def target_mismatch(
    kind: str, target: Node, name: str, value_out: str, value_in: str
) -> str | None:
    """Why ``target`` (DEF ``name``) cannot take a ``kind`` Interpolator's ``value_out`` at
    its eventIn ``value_in``, or None: a ROUTE the reader only warned of (V404) carries
    nothing, so a decoder could not restore it."""
    takes = None if target.spec is None else target.spec.event_in(value_in)
    if target.spec is not None and takes is None:
        return f"{name} ({target.type}) has no eventIn {value_in}"
    interpolator = BUILTIN_NODES.get(kind)
    sends = None if interpolator is None else interpolator.event_out(value_out)
    if takes is not None and sends is not None and takes.type != sends.type:
        return f"{name}.{value_in} is {takes.type}, the {kind} sends {sends.type}"
    return None


def _refusal(node: Node, ins: list[Route], outs: list[Route], occurrences: int) -> str | None:
    """Why this interpolator cannot be streamed exactly, or None."""
    if not outs:
        return "its value_changed goes nowhere"
    if not ins or any(r.source_node is None or r.source_node.type != "TimeSensor" for r in ins):
        return "it is not driven by a TimeSensor alone"
    if len(ins) > 1:
        return "more than one ROUTE drives it"
    if node.is_maps or ins[0].source_node is None or ins[0].source_node.is_maps:
        return "its fields or its TimeSensor's are IS-connected to a PROTO interface"
    if occurrences > 1:
        return "it is USEd elsewhere"
    if node.name is None:
        return "it has no DEF name"
    if any(r.target_node is None or r.source_field not in ("value_changed",) for r in outs):
        return "it has ROUTEs from other events than value_changed"
    for r in outs:
        assert r.target_node is not None
        mismatch = target_mismatch(
            node.type, r.target_node, r.target, r.source_field, r.target_field
        )
        if mismatch is not None:
            return f"its ROUTE to {r.target}.{r.target_field} carries nothing: {mismatch}"
    keys = np.asarray(node["key"], dtype=np.float64)
    values = np.asarray(node["keyValue"], dtype=np.float64)
    if keys.size == 0:
        return NO_KEYS
    if np.any(np.diff(keys) < 0) or not np.all(np.isfinite(keys)):
        return "its keys are not non-decreasing"
    if keys[0] < 0 or keys[-1] > 1:
        return "its keys leave [0, 1]"
    rows = values.shape[0] if values.ndim else 0
    if rows == 0 or rows % keys.size or (node.type not in MULTI_POINT and rows != keys.size):
        return "its keyValue count does not match its keys"
    if not np.all(np.isfinite(values)):
        return "its keyValue is not finite"
    timing = timing_of(ins[0].source_node)
    if not timing.cycle_interval > 0:
        return "its TimeSensor's cycleInterval is not positive"
    if not (np.isfinite(timing.cycle_interval) and timing.cycle_interval >= MIN_CYCLE_S):
        return (
            f"its TimeSensor's cycleInterval is not a finite number of at least {MIN_CYCLE_S:g} s"
        )
    return None


def _constant(node: Node) -> bool:
    """Whether every key's values are the same, so that the Interpolator only ever sends
    that value (a linear or spherical blend of equal values is that value)."""
    keys = np.asarray(node["key"])  # a key's rows of keyValue: checked by _refusal
    keyed = np.asarray(node["keyValue"], dtype=np.float64).reshape(keys.size, -1)
    return bool((keyed == keyed[0]).all())


@dataclass(frozen=True)
class _Places:
    """What stripping must not touch in a scope: nodes whose place in a list means something
    (a Switch's choice, an LOD's level, the first node of a PROTO body, which is the PROTO's
    type), and DEF names given twice (decode adds its ROUTEs at the end of the scope, where
    such a name means its last node)."""

    positional: frozenset[int]
    redefined: frozenset[str]

    @staticmethod
    def of(scope: str, statements: list[Statement], walked: list[Statement]) -> _Places:
        nodes = [n for n in walked if isinstance(n, Node)]
        positional = {
            id(item)
            for n in nodes
            for name in _POSITIONAL.get(n.type, ())
            for item in (n.fields.get(name) or [])
        }
        first = next((s for s in statements if isinstance(s, Node)), None)
        if scope and first is not None:
            positional.add(id(first))
        names = Counter(n.name for n in nodes if n.name is not None)
        return _Places(frozenset(positional), frozenset(k for k, v in names.items() if v > 1))


_POSITIONAL = {"Switch": ("choice",), "LOD": ("level",)}  # lists whose order means something


def _place_refusal(node: Node, routes: list[Route], places: _Places) -> str | None:
    """Why stripping this interpolator would change the world, or None."""
    if id(node) in places.positional:
        return "its place in its parent's list counts (Switch, LOD, a PROTO's first node)"
    names = {node.name, *(r.source for r in routes), *(r.target for r in routes)}
    again = sorted(n for n in names if n in places.redefined)
    if again:
        return f"{again[0]} is DEFined again in the file, so a ROUTE to it could not be restored"
    return None


def _fan_in_refusals(
    verdicts: list[tuple[Node, str | None]], routes: list[Route], outgoing: dict[int, list[Route]]
) -> list[tuple[Node, str | None]]:
    """The verdicts with a reason for each Interpolator that would leave though a field it
    sets is also set by a ROUTE that stays (a constant Interpolator's, a Script's): decode
    adds its ROUTEs at the end of the scope, which changes their order, and VRML leaves the
    outcome of events at one time into one eventIn to that order (diff and many browsers
    take the first).  Refusing one can make its ROUTEs stay, so this runs to a fixpoint."""
    out = list(verdicts)
    leaving = {id(n) for n, why in out if why is None and not _constant(n)}
    while True:
        staying: dict[tuple[int, str], Route] = {}
        for r in routes:
            if r.target_node is not None and id(r.source_node) not in leaving:
                staying.setdefault(_set_field(r), r)
        changed = False
        for k, (node, _) in enumerate(out):
            if id(node) not in leaving:
                continue
            clash = next((r for r in outgoing.get(id(node), []) if _set_field(r) in staying), None)
            if clash is not None:
                other, name = staying[_set_field(clash)], _set_field(clash)[1]
                out[k] = (
                    node,
                    f"{clash.target}.{name} is also set by {other.source}.{other.source_field},"
                    " whose ROUTE stays, and restoring this one would change their order",
                )
                leaving.discard(id(node))  # its ROUTEs stay from the next pass on
                changed = True
        if not changed:
            return out


def _set_field(route: Route) -> tuple[int, str]:
    """The node (by id) and field a ROUTE sets: ``set_rotation`` and ``rotation`` are one."""
    assert route.target_node is not None
    return id(route.target_node), field_name(route.target_field, route.target_node)


def timing_of(sensor: Node) -> Timing:
    return Timing(
        float(sensor["cycleInterval"]),
        bool(sensor["loop"]),
        float(sensor["startTime"]),
        float(sensor["stopTime"]),
        bool(sensor["enabled"]),
    )


def _channel(
    scope: str, node: Node, clock: Route, route: Route, parents: dict[int, str]
) -> Channel:
    assert route.target_node is not None and clock.source_node is not None
    target = route.target_node
    keys = np.array(node["key"], dtype=np.float64)
    values = np.array(node["keyValue"], dtype=np.float64).reshape(keys.size, -1)
    target_field = field_name(route.target_field, target)
    return Channel(
        number=0,
        type=channel_type(node.type, target_field, target),
        kind=node.type,
        object=route.target,
        parent=parents.get(id(target), ""),
        field=target_field,
        interpolator=node.name or "",
        time_sensor=clock.source,
        timing=timing_of(clock.source_node),
        keys=keys,
        values=values,
        scope=scope,
        routes=RouteNames(
            clock.source_field, clock.target_field, route.source_field, route.target_field
        ),
    )
