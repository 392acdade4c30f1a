"""BVH clip -> H-Anim 1.1 humanoid world: the pipeline behind ``vrmltools bvh``.

``read_bvh`` -> family (``skeletons.detect_family``) -> lead-in frames dropped
(``trim_lead_in``) -> ``map_to_hanim`` (metres, +Y up, facing +Z) -> ``resample`` to the
frame rate -> ``humanoid_scene``.  The figure is placed so that HumanoidRoot starts above the
origin (the Humanoid's ``translation`` takes the first frame's horizontal root position off).

Figure height.  The rest pose (every rotation 0, feet on the floor) is measured from the
floor to the highest joint or End Site.  That is not the person's stature: the CMU head End
Site closes a ~10 cm head bone above the skull base (about brow level, the crown is a few
centimetres higher), the Daz figure's highest End Sites are the eyes, and the CMU rest pose
splays the legs ~20 degrees.  The measured 1.37-1.53 m of the clips in ``../shared/mocap``
are therefore right; a height outside ``PLAUSIBLE_HEIGHT_M`` means a wrong unit (inches,
centimetres or millimetres read as metres differ by 2.54x or more) and is warning B104.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from vrmltools.errors import BvhError, Diagnostic, Location
from vrmltools.io import read_bytes, utf8_text
from vrmltools.mocap import DEFAULT_FPS
from vrmltools.mocap.bvh import Bvh
from vrmltools.mocap.humanoid import Figure, humanoid_scene
from vrmltools.mocap.kinematics import rest_end_sites, rest_positions
from vrmltools.mocap.resample import resample
from vrmltools.mocap.skeletons import (
    KEEP,
    HanimSkeleton,
    MappingError,
    detect_family,
    load_families,
    map_to_hanim,
)
from vrmltools.model.scene import Scene

PLAUSIBLE_HEIGHT_M = (1.2, 2.3)
MAP_COLUMNS = ("bvh_joint", "hanim_joint")


@dataclass(frozen=True)
class Options:
    """What ``vrmltools bvh`` may change: rate, unit, joint table, lead-in."""

    fps: float = DEFAULT_FPS
    scale: float | None = None  # metres per BVH unit; default: the family's
    mapping: Mapping[str, str] | None = None  # BVH joint -> H-Anim joint ("" merges)
    keep_lead_in: bool = False


@dataclass
class Conversion:
    """The world made from a clip, with what was decided on the way."""

    scene: Scene
    skeleton: HanimSkeleton
    figure: Figure
    lead_in: int  # frames dropped at the start
    height_m: float  # rest pose, floor to the highest joint or End Site
    diagnostics: list[Diagnostic] = field(default_factory=list)


def convert_bvh(bvh: Bvh, options: Options = Options(), filename: str | None = None) -> Conversion:
    """The H-Anim 1.1 world of a BVH clip (see the module notes); raises BvhError B105-B107."""
    where = Location(filename)
    family = _family(bvh, options, where)
    lead_in = (
        0 if options.keep_lead_in or family is None else load_families()[family].lead_in_frames
    )
    if bvh.n_frames - lead_in < 1:
        raise BvhError(
            f"no motion frames: the clip has {bvh.n_frames}, and the first {lead_in} are lead-in",
            where,
            code="B107",
            hint="--keep-lead-in keeps them",
        )
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is checked below
        try:
            mapped = map_to_hanim(bvh.slice_frames(lead_in), family, options.mapping, options.scale)
        except ValueError as error:
            place = _place_of(bvh, error)
            raise BvhError(
                str(error),
                where if place is None else place[0],
                code="B106",
                source_line=None if place is None else place[1],
            ) from None
        skeleton = resample(mapped, options.fps)
    if not _within_reach(skeleton):
        unit = options.scale if options.scale is not None else load_families()[str(family)].unit_m
        raise _too_large(bvh, lead_in, unit, where)
    name = os.path.splitext(os.path.basename(filename or "clip"))[0]
    figure = Figure(skeleton, name=name, placement=start_placement(skeleton), info=_info(name))
    height = rest_height(skeleton)
    diagnostics = [] if _plausible(height) else [_height_warning(height, where)]
    diagnostics += _unused_rows(bvh, options.mapping, where)
    comments = [f" {name}: BVH motion capture as an H-Anim 1.1 humanoid, made by vrmltools bvh"]
    scene = humanoid_scene(figure, comments)
    return Conversion(scene, skeleton, figure, lead_in, height, diagnostics)


def _place_of(bvh: Bvh, error: ValueError) -> tuple[Location, str] | None:
    """Where the BVH joint a mapping error is about is named in the file, if it is one."""
    joint = error.joint if isinstance(error, MappingError) else None
    return None if joint is None else bvh.joints[joint].place


FARTHEST_M = 1e9  # joint positions past this (a million km) are no figure; their squares
# and sums, as the geometry takes them, then stay far from overflowing a double


def _within_reach(skeleton: HanimSkeleton) -> bool:
    """Whether every rotation is finite and every centre, End Site and root translation is
    within :data:`FARTHEST_M`."""
    places = [skeleton.translation, *(a for j in skeleton.joints for a in (j.center, j.end_sites))]
    return bool(np.isfinite(skeleton.rotations).all()) and all(_near(a) for a in places)


def _too_large(bvh: Bvh, lead_in: int, unit: float, where: Location) -> BvhError:
    """B110 at the first joint whose OFFSET (added up from the root and scaled by ``unit``)
    or End Site is out of reach, if one is; else naming the first frame that is (the lines
    of frames are not kept: the file alone is given)."""
    far = _far_joint(bvh, unit)
    frame = None if far is not None else _far_frame(bvh.slice_frames(lead_in), unit)
    if far is not None:
        what, place = far
    elif frame is not None:
        what, place = f"frame {lead_in + frame + 1} (the root's position or a rotation)", None
    else:
        what, place = "a joint position", None
    return BvhError(
        f"{what} is past {FARTHEST_M:g} m or not a number, once the OFFSETs and positions "
        "are added up and scaled",
        where if place is None else place[0],
        code="B110",
        source_line=None if place is None else place[1],
        hint="check the file's numbers and --scale",
    )


def _far_joint(bvh: Bvh, unit: float) -> tuple[str, tuple[Location, str] | None] | None:
    """The first joint (in file order) whose rest position or End Site is out of reach,
    said for B110, and where its name is in the file."""
    with np.errstate(over="ignore", invalid="ignore"):
        rest, ends = rest_positions(bvh) * unit, rest_end_sites(bvh) * unit
    for j, joint in enumerate(bvh.joints):
        if not _near(rest[j]):
            return f"joint {joint.name!r} (its OFFSET)", joint.place
        if joint.end_site is not None and not _near(ends[j]):
            return f"the End Site of joint {joint.name!r}", joint.place
    return None


def _far_frame(bvh: Bvh, unit: float) -> int | None:
    """The first frame (0-based, of ``bvh``) with a value that is no number or a root
    position out of reach."""
    with np.errstate(over="ignore", invalid="ignore"):
        root = (bvh.joints[0].offset + bvh.translations(0)) * unit
        far = ~np.isfinite(bvh.frames).all(axis=1) | ~(np.abs(root) <= FARTHEST_M).all(axis=1)
    found = np.flatnonzero(far)
    return int(found[0]) if found.size else None


def _near(point: np.ndarray) -> bool:
    return bool((np.abs(point) <= FARTHEST_M).all())


def _unused_rows(bvh: Bvh, mapping: Mapping[str, str] | None, where: Location) -> list[Diagnostic]:
    """B108 for rows of a user's joint table that name no joint of the clip (a typo), at
    the first such row when the table says where its rows are (:class:`JointTable`)."""
    missing = sorted(set(mapping or {}) - {j.name for j in bvh.joints})
    if not missing:
        return []
    more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
    names = ", ".join(missing[:5]) + more
    message = f"the joint table names joints the clip lacks: {names}"
    if isinstance(mapping, JointTable):
        row = min((mapping.rows[name] for name in missing), key=lambda r: r[0].line)
        return [Diagnostic("B108", message, row[0], source_line=row[1])]
    return [Diagnostic("B108", message, where)]


def _family(bvh: Bvh, options: Options, where: Location) -> str | None:
    """The skeleton family, or None for a user's table with a unit of its own."""
    try:
        return detect_family(bvh)
    except BvhError as error:
        if options.mapping is not None and options.scale is not None:
            return None
        raise BvhError(error.first.message, where, code="B105", hint=error.first.hint) from None


def start_placement(skeleton: HanimSkeleton) -> tuple[float, float, float]:
    """The Humanoid translation that puts the first frame's root above the origin."""
    start = skeleton.joints[0].center + skeleton.translation[0]
    return (-float(start[0]), 0.0, -float(start[2]))


def rest_height(skeleton: HanimSkeleton) -> float:
    """Floor (y = 0 in the rest pose) to the highest joint centre or End Site, metres."""
    points = [j.center[None, :] for j in skeleton.joints] + [j.end_sites for j in skeleton.joints]
    return float(np.vstack(points)[:, 1].max())


def _plausible(height: float) -> bool:
    low, high = PLAUSIBLE_HEIGHT_M
    return low <= height <= high


def _height_warning(height: float, where: Location) -> Diagnostic:
    low, high = PLAUSIBLE_HEIGHT_M
    return Diagnostic(
        "B104",
        f"the figure is {height:.3g} m tall (rest pose, floor to the highest End Site); "
        f"people measure {low} to {high} m",
        where,
        hint="the length unit is probably wrong: give metres per BVH unit with --scale",
    )


def _info(name: str) -> list[str]:
    return [
        f"source={name}.bvh (motion capture)",
        "authorName=vrmltools bvh",
        "usageRestrictions=those of the source motion capture data",
    ]


# --- user joint tables (--map) ------------------------------------------------------------


class JointTable(dict[str, str]):
    """A joint table as read (BVH joint -> H-Anim joint), with where each row is: its
    location and text, for messages about it."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: dict[str, tuple[Location, str]] = {}


def read_mapping(path: str) -> JointTable:
    """A joint table: TAB-separated ``bvh_joint hanim_joint [note]`` with that header line.

    An empty ``hanim_joint`` merges the joint into its parent, unless the note starts with
    ``keep own name`` (as in the package's ``hanim_map.tsv``).  ``#`` starts a comment line.
    """
    where = Location(path)
    text = utf8_text(  # a missing or unreadable file: V101, as for any input
        read_bytes(path),
        path,
        lambda bad, at: BvhError(f"the joint table is {bad}", at, code="B106"),
    )
    lines = [
        (n, line)
        for n, line in enumerate(text.splitlines(keepends=True), 1)
        if not line.startswith("#")
    ]
    # TAB-separated, one row a line: no quoting, so a quote or a long name is just text
    rows = [line.rstrip("\r\n").split("\t") for _, line in lines]
    if not rows or tuple(c.strip() for c in rows[0][:2]) != MAP_COLUMNS:
        line, first = lines[0] if lines else (1, None)
        raise BvhError(
            "a joint table starts with the header line 'bvh_joint<TAB>hanim_joint'",
            replace(where, line=line, column=1),
            code="B106",
            source_line=first,
        )
    table = JointTable()
    for (number, text_of_row), row in zip(lines[1:], rows[1:], strict=True):
        _add_row(
            table, [c.strip() for c in row], replace(where, line=number, column=1), text_of_row
        )
    return table


def _add_row(table: JointTable, row: list[str], where: Location, line: str) -> None:
    if not any(row):
        return
    if len(row) < 2 or not row[0]:
        raise BvhError(
            "a joint table row needs a BVH joint name and a TAB",
            where,
            code="B106",
            source_line=line,
        )
    if row[0] in table:
        raise BvhError(
            f"BVH joint {row[0]!r} is listed twice", where, code="B106", source_line=line
        )
    keep = not row[1] and len(row) > 2 and row[2].startswith(KEEP)
    table[row[0]] = row[0] if keep else row[1]
    table.rows[row[0]] = (where, line)
