"""The shared corpus (``../shared/corpus`` beside the project), described by its STATS.tsv.

Tests that need it are parametrized over these lists and skip cleanly when it is absent.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
CORPUS = SHARED / "corpus"
MOCAP = SHARED / "mocap"
SPEC = SHARED / "spec"


@dataclass(frozen=True)
class Entry:
    path: Path
    rel: str
    category: str
    header: str
    gzip: str  # yes | no | corrupt

    @property
    def dialect(self) -> str:
        """vrml97, vrml1, x3d-classic, x3d-xml or none (as the first line says)."""
        h = self.header
        if (h.startswith("#VRML") and "V2.0" in h) or h.startswith("unknown"):
            return "vrml97"
        if h.startswith("#VRML V1.0"):
            return "vrml1"
        if h.startswith("#X3D"):
            return "x3d-classic"
        if h.startswith("XML"):
            return "x3d-xml"
        return "none"


def entries() -> list[Entry]:
    stats = CORPUS / "STATS.tsv"
    if not stats.exists():
        return []
    with stats.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    return [
        Entry(CORPUS / r["path"], r["path"], r["path"].split("/")[0], r["header"], r["gzip"])
        for r in rows
    ]


def vrml97_files() -> list[Entry]:
    """Every VRML97 file outside broken/: the files the round trips must hold for."""
    return [e for e in entries() if e.category != "broken" and e.dialect == "vrml97"]


INTERPOLATORS = [
    f"{kind}Interpolator"
    for kind in ("Position", "Orientation", "Scalar", "Color", "Coordinate", "Normal")
]


def animated_files(dialects: tuple[str, ...] = ("vrml97",)) -> list[Entry]:
    """Every world outside broken/ with a TimeSensor and an Interpolator (by STATS.tsv),
    whatever its category: VRML97 files, or those of ``dialects``."""
    stats = CORPUS / "STATS.tsv"
    if not stats.exists():
        return []
    with stats.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    moving = {
        r["path"]
        for r in rows
        if _count(r["TimeSensor"]) and any(_count(r[k]) for k in INTERPOLATORS)
    }
    return [
        e for e in entries() if e.category != "broken" and e.dialect in dialects and e.rel in moving
    ]


def _count(cell: str) -> int:
    return int(cell) if cell.isdigit() else 0


def broken_files() -> list[Entry]:
    return [e for e in entries() if e.category == "broken"]


def ids(items: list[Entry]) -> list[str]:
    return [e.rel for e in items]
