"""Plausible geometry of a humanoid's rest pose (H-Anim 1.1, facts sheet §2 rule 9).

Joint ``center`` values are rest positions in the humanoid's frame: metres, +Y up, facing
+Z, the figure's left side toward +X.  So centres must be finite, a left joint may not lie
right of its mirror joint (or of HumanoidRoot when the mirror is absent), and each knee and
ankle hangs below the joint above it.  Figures whose centres are all equal (robot models
place joints by ``translation``) are not judged.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import Humanoid, Part
from vrmltools.spec import hanim

SIDE_TOLERANCE_M = 1e-6  # left of right by less than this is "the same place"
_LEG = ("hip", "knee", "ankle")  # each below the one before in the default pose


def check_geometry(humanoid: Humanoid) -> Iterator[Diagnostic]:
    centers: dict[str, tuple[Part, tuple[float, ...]]] = {}
    for part in humanoid.of_role("Joint"):
        center = part.node.get("center")
        if not isinstance(center, tuple):
            continue
        if not all(math.isfinite(c) for c in center):
            yield Diagnostic(
                "H160",
                f"Joint {part.label} has a centre that is not finite: {center}",
                part.node.location,
                hint="give the joint's rest position in metres in the humanoid's frame",
            )
        elif part.name in hanim.joints():
            centers.setdefault(part.name, (part, center))
    if len({c for _, c in centers.values()}) < 2:
        return  # centres not given (robot models place joints by translation)
    yield from _sides(centers)
    yield from _legs(centers)


def _sides(centers: dict[str, tuple[Part, tuple[float, ...]]]) -> Iterator[Diagnostic]:
    root = centers.get(hanim.ROOT)
    for name, (part, center) in centers.items():
        if not name.startswith("l_"):
            continue
        other = centers.get("r_" + name[2:])
        reference, what = (other[1][0], f"r_{name[2:]}") if other else (None, "")
        if reference is None and root is not None:
            reference, what = root[1][0], hanim.ROOT
        if reference is not None and center[0] < reference - SIDE_TOLERANCE_M:
            yield Diagnostic(
                "H161",
                f"left Joint {name!r} lies at x={center[0]:g}, right of {what} "
                f"(x={reference:g}): left and right are swapped",
                part.node.location,
                hint="H-Anim figures face +Z with their left side toward +X; "
                "mirror the x of the centres (or swap the l_/r_ names)",
            )


def _legs(centers: dict[str, tuple[Part, tuple[float, ...]]]) -> Iterator[Diagnostic]:
    for side in "lr":
        chain = [centers[n] for n in (f"{side}_{j}" for j in _LEG) if n in centers]
        for (upper, c_up), (lower, c_low) in itertools.pairwise(chain):
            if c_low[1] > c_up[1] + SIDE_TOLERANCE_M:
                yield Diagnostic(
                    "H162",
                    f"Joint {lower.name!r} (y={c_low[1]:g}) is above {upper.name!r} "
                    f"(y={c_up[1]:g}): the legs should hang below the hips",
                    lower.node.location,
                    hint="the default pose stands upright with +Y up",
                )
