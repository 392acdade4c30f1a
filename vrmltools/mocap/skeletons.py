"""BVH skeleton families and their mapping onto H-Anim 1.1 joints.

Data (package files, one row per fact):

* ``families.tsv`` — per family: metres per file unit, leading frames that are not motion
  (reference pose, blend-in), facing of the rest pose.
* ``hanim_map.tsv`` — ``family, bvh_joint, hanim_joint, note``.  An empty ``hanim_joint`` is
  a BVH joint with no H-Anim counterpart; its ``note`` starts with the rule applied to it:

  - ``merge into parent``: the joint disappears; its bone becomes part of the parent's
    segment and its rotation is composed into the next mapped joint(s) below it
    (``q_child' = q_merged ⊗ q_child``).  This is exact only while the merged rotation leaves
    the offsets to those joints unchanged (it is 0 in every CMU clip, or the offsets are 0);
    :func:`map_to_hanim` checks that on the frames given and otherwise keeps the joint.
  - ``keep own name``: the joint stays, under its BVH name (H-Anim 1.1 §4 lets a humanoid
    add non-standard joints).  BVH joints absent from the table are kept the same way.

* The H-Anim 1.1 joint hierarchy comes from :mod:`vrmltools.spec.hanim` (the project's copy
  of ``../shared/spec/hanim-1.1-joints.tsv``; the tests check the two agree).  A mapped joint's
  parent must be an ancestor of it in that tree (levels of articulation may omit joints).

H-Anim Joint semantics used (H-Anim 1.1 Joint PROTO; VRML97 Transform, ISO/IEC 14772-1
6.52): a Joint maps its children by ``x -> T + C + R (x - C)`` with ``C = center``,
``R = rotation``, ``T = translation``; ``center`` values are absolute rest-pose (all
rotations identity) positions in the humanoid frame, metres, +Y up, facing +Z, left at +X.
Because a BVH rest pose has every joint frame aligned with the world, a BVH joint's local
rotation *is* its H-Anim rotation about its centre; only HumanoidRoot moves, by
``translation = root position - root centre``.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.resources import files

import numpy as np

from vrmltools.errors import BvhError
from vrmltools.mocap.bvh import Bvh
from vrmltools.mocap.kinematics import (
    euler_to_quaternion,
    hanim_world_positions,
    quaternion_continuous,
    quaternion_multiply,
    quaternion_rotate,
    quaternion_to_axis_angle,
    rest_end_sites,
    rest_positions,
)
from vrmltools.spec import hanim
from vrmltools.spec.hanim import is_hanim_ancestor

MERGE = "merge into parent"
KEEP = "keep own name"
ROOT = "HumanoidRoot"
CUSTOM = "custom"  # the family of a skeleton mapped by a user's table and unit
_DETECT_THRESHOLD = 0.9  # share of a file's joint names that must be in a family's table
MERGE_TOLERANCE_M = 1e-7  # how far a merged joint's rotation may move what hangs below it


@dataclass(frozen=True)
class Family:
    """One skeleton family's facts (a row of ``families.tsv``)."""

    name: str
    unit_m: float  # metres per BVH length unit
    lead_in_frames: int  # leading frames that are not part of the performance
    facing: str  # direction the rest pose faces; H-Anim wants "+Z"
    description: str


@dataclass(frozen=True, eq=False)
class HanimJoint:
    """One joint of the mapped figure; ``center`` (3,) in metres, rest pose.

    ``source`` is the BVH joint it comes from, ``merged`` the BVH joints whose rotations are
    composed into it (top-down, before ``source``'s own), ``end_sites`` (k, 3) the rest
    positions of the End Sites it carries and ``end_site_sources`` their BVH joints.
    """

    name: str
    parent: int
    center: np.ndarray
    source: int
    merged: tuple[int, ...]
    end_sites: np.ndarray
    end_site_sources: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class HanimSkeleton:
    """A BVH clip as H-Anim joints: rest centres plus per-frame local rotations.

    ``rotations`` (n_frames, n_joints, 4) are unit quaternions (w, x, y, z), sign-continuous
    in time; ``translation`` (n_frames, 3) is HumanoidRoot's ``translation`` in metres.
    ``kept`` lists BVH joints kept under their own (non-H-Anim) name.
    """

    family: str
    joints: tuple[HanimJoint, ...]
    rotations: np.ndarray
    translation: np.ndarray
    frame_time: float
    kept: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)

    def sfrotations(self) -> np.ndarray:
        """The rotations as VRML SFRotation ``(x, y, z, angle)``, (n_frames, n_joints, 4)."""
        return quaternion_to_axis_angle(self.rotations)


# --- tables --------------------------------------------------------------------------------


def _rows(name: str) -> list[dict[str, str]]:
    text = files("vrmltools.mocap").joinpath(name).read_text(encoding="utf-8")
    return list(csv.DictReader(text.splitlines(), delimiter="\t"))


def load_families() -> dict[str, Family]:
    """The rows of ``families.tsv`` by family name."""
    return {
        r["family"]: Family(
            r["family"],
            float(r["unit_m"]),
            int(r["lead_in_frames"]),
            r["facing"],
            r["description"],
        )
        for r in _rows("families.tsv")
    }


def load_mapping(family: str) -> dict[str, str]:
    """BVH joint -> H-Anim joint for one family: ``""`` merges, the BVH name itself keeps."""
    out = {}
    for row in _rows("hanim_map.tsv"):
        if row["family"] != family:
            continue
        keep = not row["hanim_joint"] and row["note"].startswith(KEEP)
        out[row["bvh_joint"]] = row["bvh_joint"] if keep else row["hanim_joint"]
    if not out:
        raise KeyError(f"no mapping for skeleton family {family!r}")
    return out


def hanim_parents() -> dict[str, str]:
    """The H-Anim 1.1 joint tree: joint -> parent joint (``""`` for HumanoidRoot)."""
    return hanim.parents()


def segment_names() -> dict[str, str]:
    """The H-Anim 1.1 segment of each joint (``l_knee`` -> ``l_calf``)."""
    return {j.name: j.segment for j in hanim.joints().values()}


# --- families ------------------------------------------------------------------------------


def detect_family(bvh: Bvh) -> str:
    """The family whose table best matches the file's joints: at least 90% of the file's
    names are in the table and 90% of the table's rows are in the file (so a small rig that
    happens to use two CMU names is not taken for a CMU release)."""
    names = set(bvh.names)
    scores = {f: _match(names, set(load_mapping(f))) for f in load_families()}
    best = max(scores, key=scores.__getitem__)
    if scores[best] < _DETECT_THRESHOLD:
        raise BvhError(
            f"skeleton not recognised: its {len(names)} joint names match the {best!r} "
            f"table ({len(load_mapping(best))} names) at best to {scores[best]:.0%}",
            code="B105",
            hint="give a joint mapping and a unit (vrmltools bvh --map FILE --scale S)",
        )
    return best


def _match(names: set[str], table: set[str]) -> float:
    common = len(names & table)
    return min(common / len(names), common / len(table))


def trim_lead_in(bvh: Bvh, family: str | None = None) -> Bvh:
    """The clip without its family's leading reference / blend-in frames."""
    family = family or detect_family(bvh)
    return bvh.slice_frames(load_families()[family].lead_in_frames)


# --- mapping -------------------------------------------------------------------------------


def map_to_hanim(
    bvh: Bvh,
    family: str | None = None,
    mapping: Mapping[str, str] | None = None,
    unit: float | None = None,
) -> HanimSkeleton:
    """The clip's skeleton and motion as H-Anim joints (see the module notes).

    ``mapping`` (BVH name -> H-Anim name, ``""`` to merge) replaces the family's table; the
    family still gives the unit unless ``unit`` (metres per BVH unit) is given.  With both
    ``mapping`` and ``unit`` no family is needed (``family`` is then ``"custom"``).  FK of
    the result (:func:`hanim_forward_kinematics`) equals FK of the BVH
    (``kinematics.forward_kinematics`` times the unit) for every joint kept.
    """
    if family is None and (mapping is None or unit is None):
        family = detect_family(bvh)
    if unit is None:
        unit = load_families()[str(family)].unit_m
    table = dict(mapping) if mapping is not None else load_mapping(str(family))
    _check_translations(bvh)
    local = _local_quaternions(bvh)
    wanted = [table.get(j.name, j.name) for j in bvh.joints]
    targets = _resolve_merges(bvh, wanted, local, MERGE_TOLERANCE_M / unit)
    parents = _kept_parents(bvh, targets)
    _check_names(bvh, targets, parents)
    rest, rest_ends = rest_positions(bvh), rest_end_sites(bvh)
    lift = np.array([0.0, -np.nanmin(np.vstack([rest, rest_ends])[:, 1]), 0.0])
    kept = [i for i, t in enumerate(targets) if t]
    joints = tuple(
        _joint(bvh, i, targets, parents, (rest + lift) * unit, (rest_ends + lift) * unit)
        for i in kept
    )
    rotations = np.stack([_composed(local, j) for j in joints], axis=1)
    root = (bvh.joints[0].offset + bvh.translations(0)) * unit
    own = tuple(bvh.joints[i].name for i in kept if targets[i] == bvh.joints[i].name)
    return HanimSkeleton(
        family or CUSTOM,
        joints,
        rotations,
        root - joints[0].center,
        bvh.frame_time,
        tuple(n for n in own if n not in hanim_parents()),
    )


def hanim_forward_kinematics(skeleton: HanimSkeleton) -> tuple[np.ndarray, np.ndarray]:
    """World joint centres (n, J, 3) and End Sites (n, E, 3, in joint order), in metres."""
    parents = np.array([j.parent for j in skeleton.joints])
    centers = np.array([j.center for j in skeleton.joints])
    owners = [k for k, j in enumerate(skeleton.joints) for _ in j.end_site_sources]
    points = np.vstack([j.end_sites for j in skeleton.joints]).reshape(-1, 3)
    return hanim_world_positions(
        parents, centers, skeleton.rotations, skeleton.translation, np.array(owners), points
    )


def _local_quaternions(bvh: Bvh) -> np.ndarray:
    """Every BVH joint's local rotation, (n_frames, J, 4)."""
    return np.stack(
        [
            euler_to_quaternion(bvh.rotations(j), jt.rotation_order)
            for j, jt in enumerate(bvh.joints)
        ],
        axis=1,
    )


class MappingError(ValueError):
    """The clip does not map to H-Anim 1.1; ``joint`` is the BVH joint at fault, if one is."""

    def __init__(self, message: str, joint: int | None = None) -> None:
        super().__init__(message)
        self.joint = joint


def _check_translations(bvh: Bvh) -> None:
    for j, joint in enumerate(bvh.joints[1:], 1):
        if joint.position_axes:
            raise MappingError(
                f"position channels on the non-root joint {joint.name!r} are not "
                "supported by the H-Anim mapping",
                j,
            )


def _resolve_merges(bvh: Bvh, targets: list[str], local: np.ndarray, tolerance: float) -> list[str]:
    """Targets with every inexact merge turned into "keep own name" (bottom-up): a merged
    joint's rotation must move no anchor (:func:`_anchors`) by more than ``tolerance``."""
    if not targets[0]:
        raise ValueError(f"the root {bvh.joints[0].name!r} cannot be merged")
    rest, rest_ends = rest_positions(bvh), rest_end_sites(bvh)
    for u in reversed(range(len(targets))):
        if targets[u]:
            continue
        anchors = _anchors(bvh, u, targets, rest, rest_ends) - rest[u]
        moved = quaternion_rotate(local[:, u, None, :], anchors) - anchors
        if np.linalg.norm(moved, axis=-1).max(initial=0.0) > tolerance:
            targets[u] = bvh.joints[u].name
    return targets


def _anchors(
    bvh: Bvh, u: int, targets: list[str], rest: np.ndarray, rest_ends: np.ndarray
) -> np.ndarray:
    """Rest points a merged joint's rotation must leave in place: the centres of the nearest
    kept joints below it and the End Sites of it and of merged joints on the way."""
    points = [] if bvh.joints[u].end_site is None else [rest_ends[u]]
    for child in bvh.children(u):
        if targets[child]:
            points.append(rest[child])
        else:
            points.extend(_anchors(bvh, child, targets, rest, rest_ends))
    return np.array(points).reshape(-1, 3)


def _kept_parents(bvh: Bvh, targets: list[str]) -> list[int]:
    """For each BVH joint, its nearest kept ancestor (-1 for the root)."""
    out = []
    for joint in bvh.joints:
        parent = joint.parent
        while parent >= 0 and not targets[parent]:
            parent = bvh.joints[parent].parent
        out.append(parent)
    return out


def _check_names(bvh: Bvh, targets: list[str], parents: list[int]) -> None:
    """Root named HumanoidRoot, names unique and known, parents H-Anim ancestors."""
    tree = hanim_parents()
    if targets[0] != ROOT:
        raise ValueError(f"the root {bvh.joints[0].name!r} must map to {ROOT}")
    first: dict[str, int] = {}
    for i, target in enumerate(targets):
        if target and target in first:  # at the second joint that takes the name
            raise MappingError(
                f"H-Anim name {target!r} used twice: by {bvh.joints[first[target]].name!r} "
                f"and {bvh.joints[i].name!r}",
                i,
            )
        first.setdefault(target, i)
    for i, target in enumerate(targets):
        if not target or i == 0:
            continue
        if target not in tree and target != bvh.joints[i].name:
            raise MappingError(
                f"{bvh.joints[i].name!r} maps to {target!r}, not an H-Anim 1.1 joint", i
            )
        above = _standard_ancestor(targets, parents, i, tree)
        if target in tree and not is_hanim_ancestor(above, target, tree):
            raise MappingError(
                f"{bvh.joints[i].name!r} -> {target!r} sits below {above!r}, "
                "which is not its ancestor in H-Anim 1.1",
                i,
            )


def _standard_ancestor(
    targets: list[str], parents: list[int], i: int, tree: Mapping[str, str]
) -> str:
    parent = parents[i]
    while targets[parent] not in tree:
        parent = parents[parent]
    return targets[parent]


def _joint(
    bvh: Bvh,
    i: int,
    targets: list[str],
    parents: list[int],
    rest: np.ndarray,
    rest_ends: np.ndarray,
) -> HanimJoint:
    """The H-Anim joint for kept BVH joint ``i``; ``rest``/``rest_ends`` in metres."""
    kept = [k for k, t in enumerate(targets) if t]
    chain: list[int] = []
    node = bvh.joints[i].parent
    while node >= 0 and not targets[node]:
        chain.insert(0, node)
        node = bvh.joints[node].parent
    carried = [i, *_merged_below(bvh, i, targets)]
    ends = tuple(s for s in carried if bvh.joints[s].end_site is not None)
    parent = kept.index(parents[i]) if parents[i] >= 0 else -1
    return HanimJoint(
        targets[i], parent, rest[i], i, tuple(chain), rest_ends[list(ends)].reshape(-1, 3), ends
    )


def _merged_below(bvh: Bvh, i: int, targets: list[str]) -> list[int]:
    """The merged joints reached from ``i`` through merged joints only (their bones and End
    Sites belong to ``i``'s segment)."""
    out = []
    for child in bvh.children(i):
        if not targets[child]:
            out += [child, *_merged_below(bvh, child, targets)]
    return out


def _composed(local: np.ndarray, joint: HanimJoint) -> np.ndarray:
    """``q_merged1 ⊗ ... ⊗ q_source`` per frame, canonical then sign-continuous in time."""
    q = local[:, joint.source]
    for u in reversed(joint.merged):
        q = quaternion_multiply(local[:, u], q)
    return quaternion_continuous(np.where(q[:1, :1] < 0, -q, q))
