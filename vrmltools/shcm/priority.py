"""Local, Global and Final Priority (Hijiri et al. 2000, §3.1) and hand corrections.

All three are natural logarithms of a visual size, so they add (docs/shcm.md):

* Local Priority ``LP = ln(L(depth) / 1 m)``: ``L`` is the extent of the body a joint's
  channel moves, from the whole figure at HumanoidRoot (``BODY_EXTENT_M``) down
  geometrically to a finger tip at the deepest H-Anim 1.1 joint (``LEAF_EXTENT_M``):
  ``LP = ln(BODY) - ln(BODY / LEAF) * depth / HANIM_MAX_DEPTH``.
* Global Priority ``GP = -ln(max(d, NEAR_M) / 1 m)`` for viewpoint distance ``d``: an
  object ``d`` metres away looks ``1 / d`` as large (the paper's perception falling with
  ``ln`` of distance).
* Final Priority ``FP = LP + GP = ln(L / d)``: the log of the visual angle the channel
  moves.  One neper (a factor ``e``) is the same amount of visual size in both terms.

Hand corrections (the paper's Data Conversion Tool step, ``--priorities FILE``): one rule a
line, ``PATTERN VALUE``, applied top to bottom to every channel one of whose names matches
the glob ``PATTERN`` (``fnmatch``, case-sensitive); ``=5`` sets FP to 5, ``+1`` / ``-2``
add to it.  ``#`` starts a comment.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase
from importlib.resources import files
from typing import TypeVar

import numpy as np

from vrmltools.errors import Diagnostic, Location, VrmlError
from vrmltools.io import read_bytes, utf8_text

BODY_EXTENT_M = 1.8  # a standing adult: what HumanoidRoot's channels move
LEAF_EXTENT_M = 0.02  # a distal finger phalanx: what the deepest joints move
NEAR_M = 0.1  # distances below this count as this (the near clip of most browsers)
REFERENCE_M = 1.0  # the unit inside the logarithms: FP = 0 is one radian of visual angle

K = TypeVar("K", bound=Hashable)


# --- Local Priority ------------------------------------------------------------------------


def hanim_depths() -> dict[str, int]:
    """Depth of every H-Anim 1.1 joint below HumanoidRoot (0), from the spec table."""
    text = files("vrmltools.spec").joinpath("hanim_1_1_joints.tsv").read_text(encoding="utf-8")
    rows = csv.DictReader(text.splitlines(), delimiter="\t")
    return {r["joint_name"]: int(r["depth_from_HumanoidRoot"]) for r in rows}


HANIM_MAX_DEPTH = max(hanim_depths().values())  # 26: the fingers' last phalanges


def joint_depths(parents: Mapping[str, str]) -> dict[str, int]:
    """Depth of each joint of one hierarchy (joint -> parent, ``""`` at the top).

    Standard H-Anim 1.1 names take their depth from the spec; any other joint is one below
    its parent (so a joint under ``l_wrist`` sits at its depth + 1), and a hierarchy with no
    standard name at all gets plain scene-graph depth.
    """
    standard = hanim_depths()
    out: dict[str, int] = {}

    def depth(name: str, seen: tuple[str, ...] = ()) -> int:
        if name in out:
            return out[name]
        if name in seen:
            raise ValueError(f"joint hierarchy has a cycle through {name!r}")
        parent = parents.get(name, "")
        found = standard.get(name)
        if found is None:
            found = 0 if not parent else depth(parent, (*seen, name)) + 1
        out[name] = found
        return found

    for joint in parents:
        depth(joint)
    return out


def local_priority(depth: int, max_depth: int = HANIM_MAX_DEPTH) -> float:
    """LP of a channel at ``depth`` (module notes); depths past ``max_depth`` count as it."""
    share = min(max(depth, 0), max_depth) / max_depth if max_depth > 0 else 0.0
    return math.log(BODY_EXTENT_M / REFERENCE_M) - math.log(BODY_EXTENT_M / LEAF_EXTENT_M) * share


# --- Global Priority -----------------------------------------------------------------------


def global_priority(distance: float) -> float:
    """GP of a channel whose object is ``distance`` scene units (metres) from the viewpoint."""
    return 0.0 - math.log(max(float(distance), NEAR_M) / REFERENCE_M)  # 0.0, not -0.0, at 1 m


def packet_distance(viewpoint: np.ndarray, position: np.ndarray) -> float:
    """The nearest an object comes to the viewpoint during a packet: positions (3,) or (n, 3)
    per frame of the packet (the nearest moment is when its errors show most)."""
    v = np.atleast_2d(np.asarray(viewpoint, dtype=np.float64))
    p = np.atleast_2d(np.asarray(position, dtype=np.float64))
    return float(np.linalg.norm(p - v, axis=1).min())


def final_priority(lp: float, gp: float) -> float:
    return lp + gp


# --- weights for the rate-distortion method ------------------------------------------------


def chain_lengths(
    parents: Mapping[str, str], centers: Mapping[str, np.ndarray]
) -> dict[str, float]:
    """Per joint, the farthest rest-pose distance from its centre to a joint below it
    (at least ``LEAF_EXTENT_M``): how far a unit rotation error at it can move a point."""
    out = {name: LEAF_EXTENT_M for name in parents}
    for name in parents:
        node, seen = parents.get(name, ""), {name}
        while node and node not in seen:
            seen.add(node)
            if node in centers and name in centers:
                reach = float(np.linalg.norm(np.asarray(centers[name]) - np.asarray(centers[node])))
                out[node] = max(out.get(node, LEAF_EXTENT_M), reach)
            node = parents.get(node, "")
    return out


def rd_weight(
    kind: str, distance: float, chain_length: float | None = None, lp: float = 0.0
) -> float:
    """The rate-distortion weight of a channel: its error times this is visual angle.

    Rotations move a chain (``chain_length`` metres when known, else ``exp(LP)``, the
    extent LP stands for); other channels' errors count one to one at the viewing scale.
    Without a measured chain the weight is ``exp(FP)``.
    """
    scale = math.exp(global_priority(distance))
    if kind == "rotation":
        return scale * (chain_length if chain_length is not None else math.exp(lp))
    return scale


# --- hand corrections ----------------------------------------------------------------------


@dataclass(frozen=True)
class PriorityRule:
    """``pattern`` glob; ``op`` ``"="`` sets FP, ``"+"`` adds ``value`` (negative to lower)."""

    pattern: str
    op: str
    value: float
    location: Location


_VALUE = re.compile(r"(=\s*[+-]?|[+-])\s*((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\Z")
# FP is a log scale (a correction of +x multiplies rd's weight by e^x): a hand correction,
# and FP after the rules, stay within this either way, so every weight stays finite.
MAX_PRIORITY = 100.0
_LINE_END = re.compile(r"\r\n|\r|\n")


def parse_priority_rules(text: str, filename: str | None = None) -> list[PriorityRule]:
    """The rules of a priorities file; a malformed line is a located error (S150, S151)."""
    rules = []
    # lines as an editor counts them (str.splitlines also breaks at \f, \v, U+2028 ...)
    for number, line in enumerate(_LINE_END.split(text), start=1):
        body = line.split("#", 1)[0].rstrip()
        stripped = body.lstrip()
        if not stripped:
            continue
        column = len(body) - len(stripped) + 1
        pattern, _, rest = stripped.partition(" ") if " " in stripped else stripped.partition("\t")
        where = Location(filename, number, column)
        if not rest.strip():
            raise VrmlError(
                f"rule {pattern!r} has no value",
                where,
                code="S150",
                source_line=line,
                hint="write PATTERN =N, PATTERN +N or PATTERN -N",
            )
        value = rest.strip()
        match = _VALUE.match(value)
        amount = _signed(*match.groups()) if match else math.nan
        if not abs(amount) <= MAX_PRIORITY:  # NaN: not a value at all
            why = "is not =N, +N or -N" if match is None else "is out of range"
            raise VrmlError(
                f"priority value {value!r} {why} (N at most {MAX_PRIORITY:g} either way)",
                Location(filename, number, line.index(value, column - 1 + len(pattern)) + 1),
                code="S151",
                source_line=line,
            )
        op = "=" if value.startswith("=") else "+"
        rules.append(PriorityRule(pattern, op, amount, where))
    return rules


def _signed(sign: str, digits: str) -> float:
    """The number of a ``=N``, ``=-N``, ``+N`` or ``-N`` value."""
    return float(("-" if sign.endswith("-") else "") + digits)


MAX_RULES_BYTES = 1 << 24  # a priorities file holds rules a line: far less than this (and
# /dev/zero, given by mistake, is refused at once instead of filling memory)


def read_priority_rules(path: str) -> list[PriorityRule]:
    """The rules of the priorities file at ``path`` (UTF-8)."""
    text = utf8_text(
        read_bytes(path, MAX_RULES_BYTES),
        path,
        lambda bad, at: VrmlError(f"priorities file is {bad}", at, code="S150"),
    )
    return parse_priority_rules(text, path)


def apply_priority_rules(
    priorities: Mapping[K, float],
    names: Mapping[K, Sequence[str]],
    rules: Sequence[PriorityRule],
) -> tuple[dict[K, float], list[Diagnostic]]:
    """FP after the rules, in file order, for channels known by ``names`` (each channel's
    names, e.g. object, ``Humanoid/object``, ``object.field``), each held within
    :data:`MAX_PRIORITY` either way.  A rule that matches no channel is a warning (S152),
    so a typo does not pass silently."""
    out = dict(priorities)
    warnings = []
    for rule in rules:
        hit = [k for k in out if any(fnmatchcase(n, rule.pattern) for n in names.get(k, ()))]
        if not hit:
            warnings.append(
                Diagnostic("S152", f"rule {rule.pattern!r} matches no channel", rule.location)
            )
        for k in hit:
            value = rule.value if rule.op == "=" else out[k] + rule.value
            out[k] = min(MAX_PRIORITY, max(-MAX_PRIORITY, value))
    return out, warnings


# --- the LP / GP / FP table (what `vrmltools priorities` prints) ----------------------------


@dataclass(frozen=True)
class ChannelPlace:
    """Where a channel sits: its names (the first is shown; all are matched by rules), its
    depth in its hierarchy (:func:`joint_depths`) and its object's viewpoint distance."""

    id: int
    names: tuple[str, ...]
    depth: int
    distance: float
    max_depth: int = HANIM_MAX_DEPTH


@dataclass(frozen=True)
class PriorityRow:
    """One line of the table: ``fp`` after hand corrections, ``lp + gp`` before them;
    ``rd`` the log of the channel's rate-distortion weight, corrections applied (on FP's
    scale: the log of the visual angle its error moves, with the measured chain below a
    joint in place of the depth estimate), None when not given or 0."""

    id: int
    name: str
    depth: int
    distance: float
    lp: float
    gp: float
    fp: float
    rd: float | None = None

    @property
    def corrected(self) -> bool:
        return not math.isclose(self.fp, self.lp + self.gp, rel_tol=0, abs_tol=1e-12)

    def as_dict(self) -> dict[str, object]:
        return {**dataclasses.asdict(self), "corrected": self.corrected}


def priority_table(
    places: Sequence[ChannelPlace],
    rules: Sequence[PriorityRule] = (),
    weights: Mapping[int, float] | None = None,
) -> tuple[list[PriorityRow], list[Diagnostic]]:
    """LP, GP and FP of every channel, hand corrections applied, highest FP first (ties by
    id), and with the channels' rd ``weights`` before corrections (``rd_weight``) the log
    of each, corrected as FP is; the warnings are rules that matched nothing (S152)."""
    lp = {p.id: local_priority(p.depth, p.max_depth) for p in places}
    gp = {p.id: global_priority(p.distance) for p in places}
    fp, warnings = apply_priority_rules(
        {p.id: lp[p.id] + gp[p.id] for p in places}, {p.id: p.names for p in places}, rules
    )
    rows = [
        PriorityRow(
            p.id,
            p.names[0],
            p.depth,
            p.distance,
            lp[p.id],
            gp[p.id],
            fp[p.id],
            _log_weight(weights, p.id, fp[p.id] - lp[p.id] - gp[p.id]),
        )
        for p in places
    ]
    return sorted(rows, key=lambda r: (-r.fp, r.id)), warnings


def _log_weight(weights: Mapping[int, float] | None, n: int, correction: float) -> float | None:
    w = None if weights is None else weights.get(n)
    return None if w is None or not w > 0 else math.log(w) + correction


def format_priority_table(rows: Sequence[PriorityRow]) -> str:
    """The table as aligned text, one channel a line (``*`` marks a hand correction)."""
    width = max([len(r.name) for r in rows] + [7])
    rd = any(r.rd is not None for r in rows)
    head = f"{'channel':>7}  {'name':<{width}}  depth  distance      LP      GP      FP"
    lines = [head + ("       rd" if rd else "")]
    for r in rows:
        mark = "*" if r.corrected else " "
        line = (
            f"{r.id:>7}  {r.name:<{width}}  {r.depth:>5}  {r.distance:>8.2f}  "
            f"{r.lp:>6.2f}  {r.gp:>6.2f}  {r.fp:>6.2f}{mark}"
        )
        if rd:
            line += f"  {r.rd:>6.2f}{mark}" if r.rd is not None else "       -"
        lines.append(line)
    return "\n".join(lines) + "\n"
