"""Compare the animation of two worlds: per channel, and in world space down each
Transform/Joint hierarchy by forward kinematics (ISO/IEC 14772-1, 6.52 Transform).

Channels are matched by scope, object, field and interpolator (then by scope, object and
field alone when that is unambiguous), sampled on a fine grid over one cycle plus every key
time, and their error reported: rotations in degrees, everything else in scene units.
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vrmltools.anim.channels import NO_KEYS, Channel, extract, refusal_notes
from vrmltools.anim.interpolate import (
    rotations_to_quaternions,
    sample_apart,
    sample_channel,
    sampling_alike,
)
from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import role_of
from vrmltools.mocap.kinematics import matrix_entries
from vrmltools.model.scene import Node, Scene

GRID = 1000  # samples per cycle, besides every key time
JOINT_GRID = 240
CHILD_FIELDS = ("children", "humanoidBody", "skeleton", "level", "choice")
TRANSFORM_FIELDS = {"translation": 3, "rotation": 4, "scale": 3, "scaleOrientation": 4, "center": 3}
HUMANOID = "Humanoid"


@dataclass
class ChannelError:
    channel: Channel
    times: np.ndarray
    errors: np.ndarray
    unit: str
    tolerance: float

    @property
    def max_error(self) -> float:
        return float(self.errors.max(initial=0.0))

    @property
    def mean_error(self) -> float:
        return float(self.errors.mean()) if self.errors.size else 0.0

    @property
    def passed(self) -> bool:
        return self.max_error <= self.tolerance

    def as_dict(self) -> dict[str, Any]:
        c = self.channel
        return {
            "object": c.object,
            "field": c.field,
            "interpolator": c.interpolator,
            "type": c.type,
            "max_error": self.max_error,
            "mean_error": self.mean_error,
            "unit": self.unit,
        }


@dataclass
class JointError:
    hierarchy: str
    joints: int  # how many named points: the Joints (or Transforms), or the Sites
    errors: np.ndarray  # (samples, joints), scene units
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (samples,) seconds
    kind: str = "joints"  # or "sites": an H-Anim humanoid's Sites, apart from its Joints

    def as_dict(self) -> dict[str, Any]:
        e = self.errors
        return {
            "hierarchy": self.hierarchy,
            "kind": self.kind,
            "joints": self.joints,
            "max": float(e.max(initial=0.0)),
            "mean": float(e.mean()) if e.size else 0.0,
            "p99": float(np.percentile(e, 99)) if e.size else 0.0,
        }


@dataclass
class DiffReport:
    channels: list[ChannelError]
    joints: list[JointError]
    # channels of one file only; where the other holds the field: its error there too
    missing: list[dict[str, Any]] = field(default_factory=list)
    tolerance: float = 1e-4
    # why some Interpolators of A and of B are no channels (S101...): what diff cannot compare
    not_compared: tuple[list[Diagnostic], list[Diagnostic]] = ([], [])

    @property
    def summary(self) -> dict[str, Any]:
        # a channel one file lacks counts with the error of what the other shows there
        held = [(m["max_error"], m["unit"]) for m in self.missing if "max_error" in m]
        errors = [(c.max_error, c.unit) for c in self.channels] + held
        rotations = [e for e, unit in errors if unit == "degrees"]
        values = [e for e, unit in errors if unit != "degrees"]
        worst = {
            kind: max((j.as_dict()["max"] for j in self.joints if j.kind == kind), default=0.0)
            for kind in ("joints", "sites")
        }
        return {
            "max_rotation_error_deg": max(rotations, default=0.0),
            "max_value_error": max(values, default=0.0),
            "max_joint_error": worst["joints"],
            "max_site_error": worst["sites"],
            "passed": all(c.passed for c in self.channels)
            and all(m.get("passed", False) for m in self.missing)  # held within tolerance
            and max(worst.values()) <= self.tolerance,
        }

    @property
    def passed(self) -> bool:
        return bool(self.summary["passed"])

    def as_dict(self) -> dict[str, Any]:
        return {
            "channels": [c.as_dict() for c in self.channels],
            "joints": [j.as_dict() for j in self.joints],
            "missing": self.missing,
            "summary": self.summary,
        }


def rotation_error_degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (degrees) of the rotation taking SFRotations ``a`` to ``b`` (n, 4)."""
    qa, qb = rotations_to_quaternions(a), rotations_to_quaternions(b)
    dot = np.abs(np.einsum("ni,ni->n", qa, qb))
    cross = np.linalg.norm(
        qa[:, :1] * qb[:, 1:] - qb[:, :1] * qa[:, 1:] + np.cross(qa[:, 1:], qb[:, 1:]), axis=1
    )
    return np.degrees(2 * np.arctan2(cross, dot))


def value_error(a: np.ndarray, b: np.ndarray, components: int) -> np.ndarray:
    """Largest distance between corresponding points (n,), scene units."""
    diff = (a - b).reshape(a.shape[0], -1, components)
    return np.linalg.norm(diff, axis=2).max(axis=1)


def sample_grid(a: Channel, b: Channel) -> np.ndarray:
    length = max(a.timing.cycle_interval, b.timing.cycle_interval)
    keys = [c.keys * c.timing.cycle_interval for c in (a, b)]
    return np.unique(np.concatenate([np.linspace(0.0, length, GRID + 1), *keys]))


def compare_channels(
    a: Channel, b: Channel, tolerance: float, angle_tolerance: float
) -> ChannelError:
    t = sample_grid(a, b)
    return _compared(a, t, sample_channel(a, t), sample_channel(b, t), tolerance, angle_tolerance)


def held_error(
    a: Channel, other: Scene, tolerance: float, angle_tolerance: float
) -> ChannelError | None:
    """``a`` against the value its field keeps in ``other``, where no channel drives it
    (a level that dropped the channel in every packet shows that value); None when
    ``other`` has no such node and field, or it is not a value of ``a``'s width."""
    node = other.defs.get(a.object) if not a.scope else None
    value = node.get(a.field) if node is not None else None
    try:
        held = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        return None
    if held.size != a.values.shape[1]:
        return None
    t = sample_grid(a, a)
    va = sample_channel(a, t)
    return _compared(a, t, va, np.broadcast_to(held, va.shape), tolerance, angle_tolerance)


def _compared(
    a: Channel,
    t: np.ndarray,
    va: np.ndarray,
    vb: np.ndarray,
    tolerance: float,
    angle_tolerance: float,
) -> ChannelError:
    if a.is_rotation:
        return ChannelError(a, t, rotation_error_degrees(va, vb), "degrees", angle_tolerance)
    components = 1 if a.kind == "ScalarInterpolator" else 3
    if va.shape != vb.shape:
        return ChannelError(a, t, np.full(t.shape, np.inf), "scene units", tolerance)
    return ChannelError(a, t, value_error(va, vb, components), "scene units", tolerance)


def match(
    a: list[Channel], b: list[Channel]
) -> tuple[list[tuple[Channel, Channel]], list[Channel], list[Channel]]:
    """Pairs, and the channels found only in ``a`` and only in ``b``."""
    by_ident = {c.ident: c for c in b}
    pairs = [(c, by_ident.pop(c.ident)) for c in a if c.ident in by_ident]
    paired = {id(x) for x, _ in pairs}
    rest_a = [c for c in a if id(c) not in paired]
    rest_b = list(by_ident.values())

    def loose(c: Channel) -> tuple[str, str, str]:
        return (c.scope, c.object, c.field)

    count_a: dict[tuple[str, str, str], int] = {}
    for c in rest_a:
        count_a[loose(c)] = count_a.get(loose(c), 0) + 1
    count_b: dict[tuple[str, str, str], int] = {}
    for c in rest_b:
        count_b[loose(c)] = count_b.get(loose(c), 0) + 1
    unique_b = {loose(c): c for c in rest_b if count_b[loose(c)] == 1}
    for c in list(rest_a):
        key = loose(c)
        if count_a[key] == 1 and key in unique_b:
            pairs.append((c, unique_b[key]))
            rest_a.remove(c)
            rest_b.remove(unique_b[key])
    return pairs, rest_a, rest_b


def diff_scenes(
    a: Scene, b: Scene, *, tolerance: float = 1e-4, angle_tolerance: float = 0.01
) -> DiffReport:
    found_a, found_b = extract(a, strippable=False), extract(b, strippable=False)
    ca, cb = found_a.channels, found_b.channels
    pairs, only_a, only_b = match(ca, cb)
    report = DiffReport(
        [compare_channels(x, y, tolerance, angle_tolerance) for x, y in pairs],
        joint_errors(a, ca, b, cb),
        tolerance=tolerance,
    )
    # side -> its channels measured against the other file's held field value
    held_in: dict[str, set[str]] = {"A": set(), "B": set()}
    for side, channels, other in (("A", only_a, b), ("B", only_b, a)):
        for c in channels:
            entry: dict[str, Any] = {
                "object": c.object,
                "field": c.field,
                "interpolator": c.interpolator,
                "only_in": side,
            }
            held = held_error(c, other, tolerance, angle_tolerance)
            if held is not None:  # what the other file shows there: its field's own value
                entry |= {
                    "max_error": held.max_error,
                    "mean_error": held.mean_error,
                    "unit": held.unit,
                    "passed": held.passed,
                }
                held_in[side].add(c.interpolator)
            report.missing.append(entry)
    report.not_compared = (
        _not_compared(found_a.refused, held_in["B"]),
        _not_compared(found_b.refused, held_in["A"]),
    )
    return report


def _not_compared(refused: list[tuple[Node, str]], held: set[str]) -> list[Diagnostic]:
    """S101 notes of one file's refused Interpolators, but not of a keyless one named as a
    channel of the other file that was measured against the field's held value: a level that
    dropped a channel in every packet decodes to such an Interpolator, and that channel is
    compared (as the value the player shows)."""
    return refusal_notes(
        [(n, why) for n, why in refused if not (why == NO_KEYS and n.name in held)],
        "is not compared",
    )


# --- forward kinematics ----------------------------------------------------------------


def _is_transform(node: Node) -> bool:
    return node.spec is not None and all(f in node.spec.fields for f in ("translation", "rotation"))


# The kinematics keep components first: a vector is (3, ...) and a matrix (3, 3, ...), the
# nodes and samples last, so that every product is a few passes over contiguous rows
# (numpy's matmul on stacks of 3 x 3 matrices costs about 100 ns a matrix).


def _matrices(rotations: np.ndarray) -> np.ndarray:
    """Rotation matrices (3, 3, ...) of SFRotations (4, ...), through their quaternions (a
    zero axis is the identity, as browsers read it)."""
    x, y, z, angle = rotations
    norm = np.sqrt(x * x + y * y + z * z)
    turned = norm > 0
    half = np.where(turned, angle / 2, 0.0)
    sin = np.sin(half) / np.where(turned, norm, 1.0)
    w = np.cos(half)
    x, y, z = (np.where(turned, sin * a, 0.0) for a in (x, y, z))
    return np.array(matrix_entries(w, x, y, z))


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``m @ v`` for matrices (3, 3, ...) and vectors (3, ...)."""
    return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for matrices (3, 3, ...)."""
    return a[:, 0, None] * b[None, 0] + a[:, 1, None] * b[None, 1] + a[:, 2, None] * b[None, 2]


_FIELD_DEFAULTS = (
    ("translation", (0.0, 0.0, 0.0)),
    ("center", (0.0, 0.0, 0.0)),
    ("rotation", (0.0, 0.0, 1.0, 0.0)),
    ("scale", (1.0, 1.0, 1.0)),
    ("scaleOrientation", (0.0, 0.0, 1.0, 0.0)),
)


def _transform_fields(
    given: list[list[np.ndarray]], values: list[dict[str, np.ndarray]], n: int
) -> list[np.ndarray]:
    """``translation, center, rotation, scale, scaleOrientation`` (width, nodes, n) each
    of Transform-like nodes, animated where ``values`` has them (n, width), else as
    ``given`` (:func:`_given`)."""
    out = []
    for f, (name, default) in enumerate(_FIELD_DEFAULTS):
        rows = np.empty((len(default), len(given), n))
        for k, (fields, mine) in enumerate(zip(given, values, strict=True)):
            rows[:, k] = mine[name].T if name in mine else fields[f][:, None]
        out.append(rows)
    return out


def _given(node: Node) -> list[np.ndarray]:
    """The node's Transform fields as the file gives them (else their defaults)."""
    out = []
    for name, default in _FIELD_DEFAULTS:
        known = node.spec is not None and name in node.spec.fields
        value = node.get(name, default) if known else default
        out.append(np.asarray(value, dtype=np.float64))
    return out


def _local(fields: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The local transform ``T C R SR S -SR -C`` of Transform-like nodes as its linear part
    (3, 3, ...) and its translation (3, ...), from their ``_FIELD_DEFAULTS`` fields."""
    t, c, r, s, so = fields
    linear = _matrices(r)
    if not np.all(s == 1.0):  # a scale: R SR S SR^-1 (S scales the rows of SR^-1)
        sr = _matrices(so)
        linear = _product(_product(linear, sr), s[:, None] * sr.swapaxes(0, 1))
    return linear, t + c - _apply(linear, c)


@dataclass(frozen=True, eq=False)
class _Tree:
    """The Transform-like nodes under a root in visit order with their world transforms
    over the samples, linear part ``linear`` (3, 3, nodes, n) and translation ``shift``
    (3, nodes, n), their animated fields, and for every node met (by id) the index of the
    nearest Transform-like node at or above it (-1: none)."""

    nodes: list[Node]
    linear: np.ndarray
    shift: np.ndarray
    values: list[dict[str, np.ndarray]]
    owner: dict[int, int]

    def named(self, wanted: frozenset[str] | None = None) -> dict[str, int]:
        """DEF name -> index of the first node of that name (of the ``wanted`` ones)."""
        out: dict[str, int] = {}
        for k, node in enumerate(self.nodes):
            name = node.name
            if name and name not in out and (wanted is None or name in wanted):
                out[name] = k
        return out

    def centers(self, which: Sequence[int], n: int) -> np.ndarray:
        """The centres (3, len(which), n) of the nodes ``which``, animated or as given."""
        out = np.empty((3, len(which), n))
        for i, k in enumerate(which):
            center = self.values[k].get("center")
            if center is None:
                out[:, i] = np.asarray(self.nodes[k].get("center", (0, 0, 0)), float)[:, None]
            else:
                out[:, i] = center.T
        return out


def joint_frames(
    root: Node, animated: dict[tuple[int, str], np.ndarray], n: int
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """DEF name -> (world matrix (n, 4, 4), centre (n, 3)) of each named Transform-like node
    under ``root``, over ``n`` samples of the animated fields."""
    tree = _tree(root, animated, n)
    named = tree.named()
    centers = tree.centers(list(named.values()), n)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, (name, k) in enumerate(named.items()):
        world = np.zeros((n, 4, 4))
        world[:, :3, :3] = np.moveaxis(tree.linear[:, :, k], -1, 0)
        world[:, :3, 3], world[:, 3, 3] = tree.shift[:, k].T, 1.0
        out[name] = (world, centers[:, i].T)
    return out


def node_origins(
    root: Node, animated: dict[tuple[int, str], np.ndarray], n: int, wanted: set[int]
) -> dict[int, np.ndarray]:
    """For the nodes under ``root`` whose ids are ``wanted``: where the origin of the space
    they are in (their own, for a Transform-like node) is in the world (n, 3)."""
    tree = _tree(root, animated, n)
    return {
        key: np.zeros((n, 3)) if k < 0 else tree.shift[:, k].T
        for key, k in tree.owner.items()
        if key in wanted
    }


def _tree(
    root: Node,
    animated: dict[tuple[int, str], np.ndarray],
    n: int,
    names: frozenset[str] | None = None,
) -> _Tree:
    # Transform-like nodes in visit order, each with the index of its nearest such ancestor
    # (-1: none), so that all their matrices are made in a few numpy calls on stacks, and
    # their world matrices a level of the tree at a time (every product is the same
    # product as node by node, so the same values).  With ``names``, only the nodes of
    # those names and the ones above them (and no ``owner``).
    found: list[tuple[Node, int]] = []
    owner: dict[int, int] = {}

    def visit(node: Node, parent: int, seen: frozenset[int]) -> None:
        if id(node) in seen:
            return
        seen = seen | {id(node)}
        if _is_transform(node):
            found.append((node, parent))
            parent = len(found) - 1
        owner.setdefault(id(node), parent)
        for name in CHILD_FIELDS:
            value = node.fields.get(name)
            for child in value if isinstance(value, list) else [value]:
                if isinstance(child, Node):
                    visit(child, parent, seen)

    visit(root, -1, frozenset())
    if names is not None:
        found, owner = _above(found, names), {}
    if not found:
        return _Tree([], np.zeros((3, 3, 0, n)), np.zeros((3, 0, n)), [], owner)
    nodes = [node for node, _ in found]
    values = [
        {f: animated[(id(node), f)] for f in TRANSFORM_FIELDS if (id(node), f) in animated}
        for node in nodes
    ]
    given = [_given(node) for node in nodes]
    # a node with no animated field has one local matrix: made once, the same product
    fixed = np.array(
        [
            not mine
            and all(v.shape == (len(d),) for v, (_, d) in zip(g, _FIELD_DEFAULTS, strict=True))
            for g, mine in zip(given, values, strict=True)
        ]
    )
    linear = np.empty((3, 3, len(nodes), n))
    shift = np.empty((3, len(nodes), n))
    for members, samples in ((np.flatnonzero(fixed), 1), (np.flatnonzero(~fixed), n)):
        if members.size:
            at = members.tolist()
            fields = _transform_fields([given[k] for k in at], [values[k] for k in at], samples)
            linear[:, :, members], shift[:, members] = _local(fields)
    parents = [p for _, p in found]
    depth: list[int] = []
    for p in parents:
        depth.append(0 if p < 0 else depth[p] + 1)
    by_depth: dict[int, list[int]] = {}
    for k, d in enumerate(depth):
        by_depth.setdefault(d, []).append(k)
    for d, level in sorted(by_depth.items()):
        if d:  # each node's world transform is its parent's times its own
            above = [parents[k] for k in level]
            outer = linear[:, :, above]
            shift[:, level] = _apply(outer, shift[:, level]) + shift[:, above]
            linear[:, :, level] = _product(outer, linear[:, :, level])
    return _Tree(nodes, linear, shift, values, owner)


def world_positions(
    root: Node,
    animated: dict[tuple[int, str], np.ndarray],
    n: int,
    names: Collection[str] | None = None,
) -> dict[str, np.ndarray]:
    """DEF name -> world position (n, 3) of each named Transform-like node under ``root``
    (a Joint's centre, where its rotation turns about); with ``names``, of those only (the
    nodes above none of them are not posed)."""
    wanted = None if names is None else frozenset(names)
    tree = _tree(root, animated, n, wanted)
    named = tree.named(wanted)
    which = list(named.values())
    at = _apply(tree.linear[:, :, which], tree.centers(which, n)) + tree.shift[:, which]
    return {name: at[:, i].T for i, name in enumerate(named)}


def world_matrices(
    root: Node, animated: dict[tuple[int, str], np.ndarray], n: int
) -> dict[str, np.ndarray]:
    """DEF name -> world matrix (n, 4, 4) of each named Transform-like node, moved to its
    centre: the joint's position and orientation (for virtual-vertex errors)."""
    out = {}
    for name, (world, center) in joint_frames(root, animated, n).items():
        at = world.copy()
        at[:, :3, 3] = np.einsum("nij,nj->ni", world[:, :3, :3], center) + world[:, :3, 3]
        out[name] = at
    return out


def animated_fields(
    scene: Scene, channels: Sequence[Channel], t: np.ndarray
) -> dict[tuple[int, str], np.ndarray]:
    """(id of the target node, field) -> its values (n, width) at stream times ``t``, for
    every channel that drives a Transform field of a node of the file (the first channel
    of a field wins); channels that sample alike are sampled together."""
    first: dict[tuple[int, str], Channel] = {}
    for channel in channels:
        target = scene.defs.get(channel.object)
        width = TRANSFORM_FIELDS.get(channel.field)
        if channel.scope or target is None or width != channel.width:
            continue  # FK follows the file's own Transform fields, SFVec3f or SFRotation
        first.setdefault((id(target), channel.field), channel)
    where = list(first)
    mine = list(first.values())
    out: dict[tuple[int, str], np.ndarray] = {}
    for group in sampling_alike(mine):
        sampled = sample_apart([mine[i] for i in group], t)
        for i, values in zip(group, sampled, strict=True):
            out[where[i]] = values
    return {key: out[key] for key in where}


def _above(found: list[tuple[Node, int]], names: frozenset[str]) -> list[tuple[Node, int]]:
    """The ``(node, parent index)`` list (parents first) cut to the nodes named in
    ``names`` and their ancestors, the parent indices renumbered."""
    needed = [False] * len(found)
    for k in range(len(found) - 1, -1, -1):  # children before their parents
        node, parent = found[k]
        needed[k] = needed[k] or node.name in names
        if needed[k] and parent >= 0:
            needed[parent] = True
    number = list(itertools.accumulate(needed, initial=-1))[1:]  # index among the kept
    kept = itertools.compress(found, needed)
    return [(node, number[p] if p >= 0 else -1) for node, p in kept]


def _hierarchy_name(root: Node, index: int) -> str:
    stack = [root]
    while stack:
        node = stack.pop()
        if node.type == HUMANOID and node.name:
            return node.name
        stack.extend(node.child_nodes())
    return root.name or f"#{index}"


def joint_errors(a: Scene, ca: list[Channel], b: Scene, cb: list[Channel]) -> list[JointError]:
    """World position error of every named Transform/Joint, per top-level hierarchy that
    holds an animated one."""
    length = max((c.timing.cycle_interval for c in [*ca, *cb]), default=0.0)
    if length <= 0:
        return []
    t = np.linspace(0.0, length, JOINT_GRID + 1)
    anim_a, anim_b = animated_fields(a, ca, t), animated_fields(b, cb, t)
    roots_b: dict[str, list[Node]] = {}  # a name DEFined twice pairs in order of appearance
    for r in b.nodes:
        if r.name:
            roots_b.setdefault(r.name, []).append(r)
    out = []
    for index, root in enumerate(a.nodes):
        if root.name:
            same_name = roots_b.get(root.name, [])
            other = same_name.pop(0) if same_name else None
        else:
            other = b.nodes[index] if index < len(b.nodes) else None
        if other is None:
            continue
        pa = world_positions(root, anim_a, t.size)
        pb = world_positions(other, anim_b, t.size)
        names = [name for name in pa if name in pb]
        moving = {k[0] for k in anim_a} | {k[0] for k in anim_b}
        if not names or not (_holds_any(root, moving) or _holds_any(other, moving)):
            continue
        errors = np.stack([np.linalg.norm(pa[k] - pb[k], axis=1) for k in names], axis=1)
        sites = _site_names(root)
        site = np.array([k in sites for k in names], dtype=bool)
        hierarchy = _hierarchy_name(root, index)
        for kind, mine in (("joints", ~site), ("sites", site)):
            if mine.any():
                out.append(JointError(hierarchy, int(mine.sum()), errors[:, mine], t, kind))
    return out


def _site_names(root: Node) -> set[str]:
    """The DEF names of the H-Anim Sites under ``root`` (fingertips and the like: their
    errors are reported apart from the Joints')."""
    return {n.name for n in _under(root) if n.name and role_of(n.spec) == "Site"}


def _holds_any(root: Node, ids: set[int]) -> bool:
    return any(id(node) in ids for node in _under(root))


def _under(root: Node) -> Iterator[Node]:
    """``root`` and every node under it, each once."""
    stack, seen = [root], set()
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        yield node
        stack.extend(node.child_nodes())


def format_diff(report: DiffReport) -> str:
    lines = []
    for c in report.channels:
        mark = "ok  " if c.passed else "OVER"
        ch = c.channel
        lines.append(
            f"{mark} {ch.object}.{ch.field} ({ch.interpolator}, {ch.type}): "
            f"max {c.max_error:.3g} mean {c.mean_error:.3g} {c.unit}"
        )
    for j in report.joints:
        d = j.as_dict()
        lines.append(
            f"{d['kind']} {d['hierarchy']} ({d['joints']}): max {d['max']:.3g} "
            f"mean {d['mean']:.3g} p99 {d['p99']:.3g} scene units"
        )
    for m in report.missing:
        other = "B" if m["only_in"] == "A" else "A"
        held = ""
        if "max_error" in m:
            held = (
                f": {other} holds the field's value, max {m['max_error']:.3g} mean "
                f"{m['mean_error']:.3g} {m['unit']}"
            )
        lines.append(f"missing in {other}: {m['object']}.{m['field']} ({m['interpolator']}){held}")
    s = report.summary
    one_side = f" and {len(report.missing)} in one file only" if report.missing else ""
    lines.append(
        f"{len(report.channels)} channels in both{one_side}: "
        f"max rotation error {s['max_rotation_error_deg']:.3g} deg, "
        f"max value error {s['max_value_error']:.3g}, max joint error {s['max_joint_error']:.3g}"
        + (f", max site error {s['max_site_error']:.3g}" if s["max_site_error"] else "")
        + ": "
        + ("passed" if s["passed"] else "FAILED")
    )
    return "\n".join(lines) + "\n"
