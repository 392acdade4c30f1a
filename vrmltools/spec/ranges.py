"""The value ranges of VRML97 fields (ISO/IEC 14772-1), as data: ``vrml97_ranges.tsv``.

A row is ``node, field, low, high, low_end, source``: an empty bound is unbounded, and
``low_end`` is ``open`` where the low bound itself is out (a radius of 0).  Most rows are
the ranges the X3D 3.3 schema gives the nodes X3D kept from VRML97 (a test holds them to
it); the rest are 14772-1's positive sizes.  Colours are in [0, 1] by their type (5.2).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from typing import Any

import numpy as np

from vrmltools.spec.nodes import BUILTIN_NODES


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    low_open: bool

    def outside(self, value: Any) -> list[float]:
        """The numbers of a field value outside the range (NaN too): an array's in one
        numpy pass, a number's or a tuple's in Python (a Material's are a few each)."""
        if isinstance(value, np.ndarray):
            flat = value.ravel().astype(np.float64, copy=False)
            return flat[~self._inside(flat)].tolist()
        items = value if isinstance(value, tuple) else (value,)
        return [float(v) for v in items if not self._inside(v)]

    def _inside(self, value: Any) -> Any:
        """Within the range, to the few digits files write (pi/2 written 1.5708 is in
        (0, pi/2]): a bool, or bools for an array."""
        low, high = self.low - _slack(self.low), self.high + _slack(self.high)
        above = value > self.low if self.low_open else value >= low
        return above & (value <= high)

    def __str__(self) -> str:
        opening = "(" if self.low_open or math.isinf(self.low) else "["
        closing = ")" if math.isinf(self.high) else "]"
        return f"{opening}{self.low:g}, {self.high:g}{closing}"


def _slack(bound: float) -> float:
    return 0.0 if math.isinf(bound) else 1e-4 * max(1.0, abs(bound))


COLOR = Range(0.0, 1.0, False)
_COLOR_TYPES = ("SFColor", "MFColor")


@cache
def field_ranges() -> dict[tuple[str, str], Range]:
    """(node, field) -> its range, for the fields 14772-1 bounds."""
    text = files("vrmltools.spec").joinpath("vrml97_ranges.tsv").read_text(encoding="utf-8")
    rows = csv.DictReader(text.splitlines(), delimiter="\t")
    return {
        (r["node"], r["field"]): Range(
            float(r["low"]) if r["low"] else -math.inf,
            float(r["high"]) if r["high"] else math.inf,
            r["low_end"] == "open",
        )
        for r in rows
    }


@cache
def node_ranges(node_type: str) -> dict[str, Range]:
    """The bounded fields of a built-in node type, colours included (most have none)."""
    spec = BUILTIN_NODES.get(node_type)
    colors = [] if spec is None else [n for n, f in spec.fields.items() if f.type in _COLOR_TYPES]
    own = {field: r for (node, field), r in field_ranges().items() if node == node_type}
    return {**dict.fromkeys(colors, COLOR), **own}
