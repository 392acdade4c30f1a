"""Field values H-Anim 1.1 gives a meaning to (facts sheet §2): a Joint's ``llimit``,
``ulimit`` and ``stiffness`` hold 3 values (x, y, z; stiffness from 0 to 1) or none, a
Segment's ``momentsOfInertia`` is a 3x3 matrix (9 values) or none, and a Displacer has one
offset in ``displacements`` per index in ``coordIndex``."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import Humanoid, Part

_COUNTS = {  # role -> (field, the one count it may hold besides none, what the values are)
    "Joint": (
        ("llimit", 3, "lower limits about x, y, z"),
        ("ulimit", 3, "upper limits about x, y, z"),
        ("stiffness", 3, "stiffness about x, y, z"),
    ),
    "Segment": (("momentsOfInertia", 9, "a 3x3 matrix"),),
}


def check_values(humanoid: Humanoid) -> Iterator[Diagnostic]:
    for part in humanoid.parts:
        for name, count, meaning in _COUNTS.get(part.role, ()):
            values = _array(part, name)
            if values is not None and values.size not in (0, count):
                yield _odd(
                    part,
                    f"{name} holds {values.size} value{_s(values.size)}; "
                    f"H-Anim 1.1 means {count} ({meaning}) or none",
                )
        stiffness = _array(part, "stiffness") if part.role == "Joint" else None
        if stiffness is not None and ((stiffness < 0) | (stiffness > 1)).any():
            yield _odd(part, f"stiffness {stiffness.tolist()} is outside 0..1")
        if part.role == "Displacer":
            index, offsets = _array(part, "coordIndex"), _array(part, "displacements")
            n = 0 if index is None else index.size
            m = 0 if offsets is None else len(offsets)
            if n != m:
                yield _odd(
                    part, f"{m} displacements for {n} coordIndex entries; H-Anim 1.1 gives one each"
                )


def _s(n: int) -> str:
    return "" if n == 1 else "s"


def _array(part: Part, name: str) -> np.ndarray | None:
    value = part.node.get(name)
    if value is None or isinstance(value, (str, bool)):
        return None
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None  # not numbers: the reader has said so


def _odd(part: Part, what: str) -> Diagnostic:
    return Diagnostic(
        "H163",
        f"{part.role} {part.label}: {what}",
        part.node.location,
        hint="H-Anim applications read these fields by that layout",
    )
