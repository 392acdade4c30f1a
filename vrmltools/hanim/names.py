"""Standard names and their near misses (H-Anim 1.1 §3-4; 2.0 renames from facts sheet §6).

A near miss is a name that is not standard but reads as a standard one: another case,
a ``hanim_`` prefix (the DEF convention leaking into ``name``), a 2.0 name
(``humanoid_root``, ``l_talocrural``), a segment's name used for its joint, or a typo
(:mod:`difflib` similarity at least :data:`TYPO_CUTOFF`, compared in lower case).  A standard
joint or segment name with a suffix of its own (``l_middistal_tip``), or numbered on
(``l_index4``, ``vt13``, ``l_hip2``), is an addition, not a typo.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from functools import cache

from vrmltools.spec import hanim

TYPO_CUTOFF = 0.85
ALSO = 0.05  # a name this much less similar than the nearest is suggested beside it
PREFIX = "hanim_"
# 200x feature-point Sites (§4): sellion_pt is 1.1's sellion.  (A 200x "_view" Site carries
# a viewpoint, which 1.1 has no Site for: it is an extra Site, not a near miss.)
LATER_SITE_SUFFIXES = ("_pt",)


def standard_names(role: str) -> Mapping[str, str]:
    """The standard names of a role: name -> itself (joints, segments) or its segment."""
    if role == "Joint":
        return {n: n for n in hanim.joints()}
    if role == "Segment":
        return {n: n for n in hanim.segments()}
    return hanim.sites()


@cache
def _lower(role: str) -> dict[str, str]:
    return {n.lower(): n for n in standard_names(role)}


def near_miss(name: str, role: str) -> tuple[str, str] | None:
    """``(standard name, why)`` when ``name`` is a near miss of a standard ``role`` name."""
    names, lower = standard_names(role), _lower(role)
    if name in names or not name:
        return None
    stripped = name[len(PREFIX) :] if name.lower().startswith(PREFIX) else ""
    if stripped in names or stripped.lower() in lower:
        return lower[stripped.lower()], f"drop the {PREFIX!r} prefix (it belongs in the DEF name)"
    if name.lower() in lower:
        return lower[name.lower()], "names are case-sensitive"
    later = _later_name(name, role)
    if later:
        return later, "that is the H-Anim 2.0 name; 1.1 calls it otherwise"
    if role == "Joint" and name in hanim.segments():
        return hanim.segments()[name], f"{name!r} is the segment; its joint is named otherwise"
    if role == "Segment" and name in hanim.joints():
        return hanim.joints()[
            name
        ].segment, f"{name!r} is the joint; its segment is named otherwise"
    if _built_on_standard(name):
        return None  # "l_middistal_tip": an addition named after its segment, not a typo
    close = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=TYPO_CUTOFF)
    if close and _DIGITS.sub("", name.lower()) != _DIGITS.sub("", close[0]):
        # names nearly as near are named too (l_eye_joint: eyelid, eyeball or eyebrow?)
        best = difflib.SequenceMatcher(None, name.lower(), close[0]).ratio()
        near = difflib.get_close_matches(name.lower(), list(lower), n=3, cutoff=best - ALSO)
        others = [lower[c] for c in near if c != close[0]]
        return lower[close[0]], "a typo?" + (f" Or {' or '.join(others)}?" if others else "")
    return None  # no standard name near, or a numbered one more (l_index4, vt13): an addition


_DIGITS = re.compile(r"[0-9]+")


def _built_on_standard(name: str) -> bool:
    """The name is a standard joint or segment name with a ``_suffix`` of its own."""
    head = name
    while "_" in head:
        head = head.rsplit("_", 1)[0]
        if head in hanim.segments() or head in hanim.joints():
            return True
    return False


def _later_name(name: str, role: str) -> str | None:
    if role == "Joint":
        return hanim.hanim2_aliases().get(name)
    if role == "Site":
        for suffix in LATER_SITE_SUFFIXES:
            base = name.removesuffix(suffix)
            if base != name and base in hanim.sites():
                return base
    return None
