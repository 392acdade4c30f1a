"""H-Anim 1.1 as data: joints, segments, sites and the five PROTO interfaces.

Tables (package files; facts from ``../shared/spec/hanim-1.1.md``):

* ``hanim_1_1_joints.tsv`` — the 94 joints: parent, depth, segment, side, group, lowest
  Level of Articulation, H-Anim 2.0 name (facts sheet §3).
* ``hanim_1_1_interfaces.tsv`` — the Humanoid, Joint, Segment, Site and Displacer PROTO
  interfaces (§1); ``required`` says which items a checker insists on (``optional`` for
  Site: any subset of its items is accepted, §1 "validator advice").
* ``hanim_later_fields.tsv`` — interface items that arrive with 200x / ISO 19774 (§6), and
  known vendor extensions.
* ``hanim_1_1_sites.tsv`` — feature-point and end-effector Site names with the segment
  they sit on (§4).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib.resources import files

ROOT = "HumanoidRoot"
ROLES = ("Humanoid", "Joint", "Segment", "Site", "Displacer")
# Face joints that only some 1.1-era sources have (facts sheet §7): not needed for LOA 3.
DISPUTED_FACE_JOINTS = frozenset(
    {"l_eyelid_joint", "r_eyelid_joint", "l_eyebrow_joint", "r_eyebrow_joint", "temporomandibular"}
)


@dataclass(frozen=True)
class StandardJoint:
    """One row of ``hanim_1_1_joints.tsv``."""

    name: str
    parent: str  # "" for HumanoidRoot
    depth: int
    segment: str
    side: str  # l | r | c
    group: str
    loa: int
    hanim2_name: str


@dataclass(frozen=True)
class InterfaceItem:
    """One item of an H-Anim 1.1 PROTO interface."""

    node: str
    access: str
    type: str
    name: str
    default: str  # VRML text, "" for events
    required: str  # yes | no | optional


@dataclass(frozen=True)
class LaterField:
    node: str
    name: str
    version: str  # 200x | 2.0 | other (vendor extension seen in the wild)
    note: str


def _rows(name: str) -> list[dict[str, str]]:
    text = files("vrmltools.spec").joinpath(name).read_text(encoding="utf-8")
    return list(csv.DictReader(text.splitlines(), delimiter="\t", quoting=csv.QUOTE_NONE))


@cache
def joints() -> dict[str, StandardJoint]:
    """The 94 standard joints by name, in table order (root first)."""
    return {
        r["joint_name"]: StandardJoint(
            r["joint_name"],
            r["parent_joint"].strip("-"),
            int(r["depth_from_HumanoidRoot"]),
            r["segment_name"],
            r["side"],
            r["group"],
            int(r["loa"]),
            r["hanim2_joint_name"],
        )
        for r in _rows("hanim_1_1_joints.tsv")
    }


@cache
def parents() -> dict[str, str]:
    """joint -> parent joint (``""`` for HumanoidRoot)."""
    return {j.name: j.parent for j in joints().values()}


@cache
def segments() -> dict[str, str]:
    """segment -> the joint it belongs to."""
    return {j.segment: j.name for j in joints().values()}


@cache
def hanim2_aliases() -> dict[str, str]:
    """H-Anim 2.0 joint name -> 1.1 name, for the names that changed."""
    return {j.hanim2_name: j.name for j in joints().values() if j.hanim2_name != j.name}


@cache
def interfaces() -> dict[str, dict[str, InterfaceItem]]:
    """role -> item name -> item, for the five H-Anim 1.1 PROTOs."""
    out: dict[str, dict[str, InterfaceItem]] = {role: {} for role in ROLES}
    for r in _rows("hanim_1_1_interfaces.tsv"):
        item = InterfaceItem(
            r["node"], r["access"], r["type"], r["name"], r["default"], r["required"]
        )
        out[item.node][item.name] = item
    return out


@cache
def later_fields() -> dict[str, dict[str, LaterField]]:
    """role -> item name -> the later version (or vendor) that has it."""
    out: dict[str, dict[str, LaterField]] = {role: {} for role in ROLES}
    for r in _rows("hanim_later_fields.tsv"):
        out[r["node"]][r["name"]] = LaterField(r["node"], r["name"], r["version"], r["note"])
    return out


@cache
def sites() -> dict[str, str]:
    """Standard Site name -> the segment it sits on."""
    return {r["name"]: r["segment"] for r in _rows("hanim_1_1_sites.tsv")}


@cache
def chain_tip(joint: str) -> str | None:
    """The standard end-effector Site (``..._tip``) at the end of the chain below ``joint``
    in the H-Anim tree, when there is exactly one: ``l_midtarsal`` and ``l_ankle`` ->
    ``l_forefoot_tip``, ``l_index2`` -> ``l_index_distal_tip``; None for ``l_wrist`` (five
    fingers) or ``l_eyeball_joint`` (none).  A figure whose chain ends early has its end
    there (a motion-capture hand that stops at the middle phalanx)."""
    owner = segments()
    tips = [
        name
        for name, segment in sites().items()
        if name.endswith("_tip") and _at_or_below(owner.get(segment, ""), joint)
    ]
    return tips[0] if len(tips) == 1 else None


def _at_or_below(name: str, joint: str) -> bool:
    tree = parents()
    while name:
        if name == joint:
            return True
        name = tree.get(name, "")
    return False


def loa_joints(level: int) -> frozenset[str]:
    """The joints a figure needs for Level of Articulation ``level`` (cumulative, §3)."""
    needed = {j.name for j in joints().values() if j.loa <= level}
    return frozenset(needed - DISPUTED_FACE_JOINTS if level >= 3 else needed)


def loa_reached(names: set[str]) -> int | None:
    """The highest LOA whose joints are all in ``names``; None without HumanoidRoot."""
    reached = None
    for level in range(4):
        if not loa_joints(level) <= names:
            break
        reached = level
    return reached


def mirror(name: str) -> str | None:
    """The other side's name of an ``l_``/``r_`` name, else None."""
    if name[:2] == "l_":
        return "r_" + name[2:]
    if name[:2] == "r_":
        return "l_" + name[2:]
    return None


def is_hanim_ancestor(ancestor: str, joint: str, parents: Mapping[str, str]) -> bool:
    """True when ``ancestor`` is above ``joint`` in the H-Anim 1.1 tree."""
    node = parents.get(joint, "")
    while node:
        if node == ancestor:
            return True
        node = parents.get(node, "")
    return False
