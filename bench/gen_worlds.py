"""Deterministic generator of large, geometry-heavy VRML97 worlds for the speed benchmark.

Usage::

    python bench/gen_worlds.py --size-mb 5 20 50 -o bench/worlds/

writes ``world_5mb.wrl``, ``world_20mb.wrl`` and ``world_50mb.wrl``. The same arguments give the
same bytes on every run: all randomness comes from ``numpy.random.RandomState`` (whose stream
numpy keeps frozen across releases) with a fixed seed, and numbers are formatted with Python's
``%`` operator. ``generate(size_bytes, seed)`` returns the text for reuse in tests.

The worlds imitate what exporters write: a header and comments, WorldInfo, NavigationInfo,
Viewpoints, Background and lights, PROTO declarations and instances, grouped and DEF-named
Transforms holding Shapes with Appearance/Material, IndexedFaceSets with Coordinate, Normal,
TextureCoordinate and Color (``-1`` face terminators, optional normalIndex), ElevationGrids,
IndexedLineSets, PointSets, USE of DEF'd geometry and appearances, and an animation section
(TimeSensor, PositionInterpolator, OrientationInterpolator, ROUTEs). Each object is written in one
of several exporter number styles (fixed 6 decimals, ``%g`` with 6 or 7 significant digits,
leading-dot ``.5``, compact exponents ``-1.5e-3``, integers), with or without commas between
vectors and with a line break every few values.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Surface = Callable[[FloatArray, FloatArray, np.random.RandomState], FloatArray]

MB = 1_000_000
_LEADING_ZERO = re.compile(r"(?<![\d.])0\.(?=\d)")
_EXPONENT = re.compile(r"e([+-])0*(\d)")


@dataclass(frozen=True)
class Style:
    """How one exporter writes numbers and lists."""

    name: str
    fmt: str  # printf conversion for one float
    per_line: int  # vectors (or scalars / 4) per line
    comma: bool  # comma after each vector / index
    leading_dot: bool = False  # 0.5 -> .5
    short_exp: bool = False  # 1e-05 -> 1e-5
    index_per_line: int = 2  # faces per line in coordIndex


STYLES: tuple[Style, ...] = (
    Style("max", "%.4g", per_line=3, comma=True, index_per_line=3),
    Style("blender", "%.6f", per_line=1, comma=True, index_per_line=1),
    Style("cosmo", "%.6g", per_line=4, comma=False, leading_dot=True, index_per_line=4),
    Style("sci", "%.7g", per_line=2, comma=True, short_exp=True, index_per_line=2),
    Style("cad", "%.0f", per_line=5, comma=True, index_per_line=5),
    Style("plain", "%.6g", per_line=2, comma=False, index_per_line=2),
    Style("matlab", "%.5e", per_line=1, comma=False, index_per_line=1),
)


@dataclass
class WorldState:
    """Names defined so far, for USE and ROUTE references."""

    geometries: list[str] = field(default_factory=list)
    appearances: list[str] = field(default_factory=list)
    part_count: int = 0


# ----------------------------------------------------------------------------- number formatting


def post_process(text: str, style: Style) -> str:
    """Apply the exporter's textual quirks to already formatted numbers."""
    if style.leading_dot:
        text = _LEADING_ZERO.sub(".", text)
    if style.short_exp:
        text = _EXPONENT.sub(r"e\1\2", text)
    return text


def format_vectors(values: FloatArray, style: Style, indent: str, fmt: str | None = None) -> str:
    """Format an (n, k) array as rows of k numbers, ``style.per_line`` rows per line."""
    n, k = values.shape
    one = " ".join([fmt or style.fmt] * k)
    sep = ", " if style.comma else " "
    per_line = max(1, style.per_line if k > 1 else style.per_line * 4)
    full, rest = divmod(n, per_line)
    tail = "," if style.comma else ""
    line = indent + sep.join([one] * per_line) + tail + "\n"
    template = line * full
    if rest:
        template += indent + sep.join([one] * rest) + tail + "\n"
    text = template % tuple(values.ravel().tolist())
    return post_process(text, style)


def format_polylines(lines: list[IntArray], style: Style, indent: str, per_line: int = 12) -> str:
    """Format polylines as an MFInt32 index list with ``-1`` terminators, wrapped."""
    sep = ", " if style.comma else " "
    flat = np.concatenate([np.append(line, -1) for line in lines]).tolist()
    rows = [flat[i : i + per_line] for i in range(0, len(flat), per_line)]
    tail = "," if style.comma else ""
    return "".join(indent + sep.join(map(str, row)) + tail + "\n" for row in rows)


def format_quads(quads: IntArray, style: Style, indent: str) -> str:
    """Format an (n, m) array of faces with m corners each, ``-1`` after each face."""
    n, m = quads.shape
    sep = ", " if style.comma else " "
    one = sep.join(["%d"] * (m + 1))
    per_line = style.index_per_line
    full, rest = divmod(n, per_line)
    tail = "," if style.comma else ""
    line = indent + sep.join([one] * per_line) + tail + "\n"
    template = line * full
    if rest:
        template += indent + sep.join([one] * rest) + tail + "\n"
    terminated = np.hstack([quads, -np.ones((n, 1), dtype=np.int64)])
    return template % tuple(terminated.ravel().tolist())


def fixed(values: FloatArray, decimals: int) -> str:
    """Space-separated fixed-point numbers."""
    return " ".join(f"{v:.{decimals}f}" for v in values.tolist())


def num(value: float, style: Style) -> str:
    """Format one float in the style (for SF fields)."""
    fmt = "%.4g" if style.fmt == "%.0f" else style.fmt
    return post_process(fmt % value, style)


def vec(values: FloatArray | list[float], style: Style) -> str:
    """Format a short vector for an SF field."""
    return " ".join(num(float(v), style) for v in values)


# ----------------------------------------------------------------------------- geometry


def _blob(u: FloatArray, v: FloatArray, rng: np.random.RandomState) -> FloatArray:
    theta, phi = u * 2 * math.pi, v * math.pi
    a = rng.uniform(0.05, 0.3, size=3)
    f = rng.randint(2, 7, size=3)
    r = 1 + a[0] * np.sin(f[0] * theta) * np.sin(f[1] * phi) + a[1] * np.cos(f[2] * phi)
    return np.stack(
        [r * np.sin(phi) * np.cos(theta), r * np.cos(phi), r * np.sin(phi) * np.sin(theta)], -1
    )


def _torus(u: FloatArray, v: FloatArray, rng: np.random.RandomState) -> FloatArray:
    big, small = 1.0, rng.uniform(0.15, 0.45)
    theta, phi = u * 2 * math.pi, v * 2 * math.pi
    r = big + small * np.cos(phi)
    return np.stack([r * np.cos(theta), small * np.sin(phi), r * np.sin(theta)], -1)


def _terrain(u: FloatArray, v: FloatArray, rng: np.random.RandomState) -> FloatArray:
    h = np.zeros_like(u)
    for _ in range(4):
        fx, fz, ph = rng.uniform(0.5, 6), rng.uniform(0.5, 6), rng.uniform(0, 6.3)
        h += rng.uniform(0.02, 0.2) * np.sin(fx * u * 6.3 + ph) * np.cos(fz * v * 6.3)
    return np.stack([u * 2 - 1, h, v * 2 - 1], -1)


def _vase(u: FloatArray, v: FloatArray, rng: np.random.RandomState) -> FloatArray:
    theta = u * 2 * math.pi
    k = rng.uniform(1.5, 4.0)
    r = 0.3 + 0.25 * np.sin(v * k * math.pi) ** 2 + 0.1 * v
    return np.stack([r * np.cos(theta), v * 2 - 1, r * np.sin(theta)], -1)


SURFACES: tuple[Surface, ...] = (_blob, _torus, _terrain, _vase)


def surface_mesh(
    nu: int, nv: int, rng: np.random.RandomState
) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """Points, unit normals, texture coordinates and quads of a parametric surface."""
    surf = SURFACES[rng.randint(len(SURFACES))]
    uu, vv = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    pts = surf(uu, vv, rng)
    pts = pts + rng.normal(0, 0.002, size=pts.shape)
    du = np.gradient(pts, axis=0)
    dv = np.gradient(pts, axis=1)
    nrm = np.cross(du, dv)
    length = np.linalg.norm(nrm, axis=-1, keepdims=True)
    nrm = np.where(length > 1e-12, nrm / np.maximum(length, 1e-12), np.array([0.0, 1.0, 0.0]))
    tex = np.stack([uu, vv], -1)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return pts.reshape(-1, 3), nrm.reshape(-1, 3), tex.reshape(-1, 2), quads.astype(np.int64)


def triangulate(quads: IntArray) -> IntArray:
    """Split each quad into two triangles."""
    a = quads[:, [0, 1, 2]]
    b = quads[:, [0, 2, 3]]
    return np.stack([a, b], 1).reshape(-1, 3)


# ----------------------------------------------------------------------------- node writers


def material(rng: np.random.RandomState, style: Style) -> str:
    """A Material node with exporter-like fields."""
    diffuse = rng.uniform(0.05, 1.0, 3)
    parts = [f"diffuseColor {vec(diffuse, style)}"]
    if rng.rand() < 0.7:
        parts.append(f"ambientIntensity {num(rng.uniform(0, 0.4), style)}")
        parts.append(f"specularColor {vec(rng.uniform(0, 0.6, 3), style)}")
        parts.append(f"shininess {num(rng.uniform(0.05, 0.9), style)}")
    if rng.rand() < 0.2:
        parts.append(f"emissiveColor {vec(rng.uniform(0, 0.2, 3), style)}")
    if rng.rand() < 0.15:
        parts.append(f"transparency {num(rng.uniform(0.1, 0.7), style)}")
    return "Material {\n" + "".join(f"          {p}\n" for p in parts) + "        }"


def appearance(name: str, rng: np.random.RandomState, style: Style) -> str:
    """A DEF'd Appearance, sometimes with a texture and transform."""
    body = f"        material {material(rng, style)}\n"
    if rng.rand() < 0.25:
        tex = ["wood.jpg", "stone.png", "metal.jpg", "fabric.png"][rng.randint(4)]
        body += f'        texture ImageTexture {{ url [ "textures/{tex}" ] }}\n'
        if rng.rand() < 0.5:
            scale = vec(rng.uniform(1, 8, 2).round(1), style)
            body += f"        textureTransform TextureTransform {{ scale {scale} }}\n"
    return f"DEF {name} Appearance {{\n{body}      }}"


def indexed_face_set(name: str, budget: int, rng: np.random.RandomState, style: Style) -> str:
    """A DEF'd IndexedFaceSet sized to roughly ``budget`` bytes."""
    verts = int(max(16, min(40_000, budget / 110)))
    nu = int(max(3, min(400, math.sqrt(verts) * rng.uniform(0.6, 1.6))))
    nv = max(2, verts // (nu + 1) - 1)
    pts, nrm, tex, quads = surface_mesh(nu, nv, rng)
    size = rng.uniform(0.5, 40.0)
    if style.name == "cad":  # millimetres
        size = rng.uniform(200.0, 3000.0)
    elif style.name == "sci":  # a micro-scale scan: most values get an exponent
        size = rng.uniform(5e-5, 5e-4)
    faces = triangulate(quads) if rng.rand() < 0.5 else quads
    ind = "          "
    out = [f"DEF {name} IndexedFaceSet {{\n"]
    out.append("        solid FALSE\n" if rng.rand() < 0.5 else "")
    out.append(f"        creaseAngle {num(rng.choice([0.5, 0.785398, 1.5708, 3.14]), style)}\n")
    out.append(f"        coord DEF {name}-COORD Coordinate {{ point [\n")
    out.append(format_vectors(pts * size, style, ind))
    out.append("        ] }\n")
    normal_fmt = "%.4f" if style.name in ("max", "cad") else None
    has_normals = rng.rand() < 0.75
    if has_normals:
        out.append("        normal Normal { vector [\n")
        out.append(format_vectors(nrm, style, ind, normal_fmt))
        out.append("        ] }\n")
    if rng.rand() < 0.6:
        out.append("        texCoord TextureCoordinate { point [\n")
        out.append(format_vectors(tex * rng.choice([1.0, 2.0, 4.0]), style, ind, normal_fmt))
        out.append("        ] }\n")
    color_mode = rng.randint(3)  # 0 none, 1 per vertex, 2 per face
    if color_mode == 1:
        col = np.clip(0.5 + 0.5 * nrm * rng.uniform(0.3, 1.0), 0, 1)
        out.append("        color Color { color [\n")
        out.append(format_vectors(col, style, ind, "%.3g"))
        out.append("        ] }\n")
    elif color_mode == 2:
        col = rng.uniform(0, 1, size=(len(faces), 3))
        out.append("        colorPerVertex FALSE\n        color Color { color [\n")
        out.append(format_vectors(col, style, ind, "%.3g"))
        out.append("        ] }\n")
    coord_index = format_quads(faces, style, ind)
    out.append("        coordIndex [\n" + coord_index + "        ]\n")
    if has_normals and rng.rand() < 0.5:
        out.append("        normalIndex [\n" + coord_index + "        ]\n")
    out.append("      }")
    return "".join(out)


def elevation_grid(name: str, budget: int, rng: np.random.RandomState, style: Style) -> str:
    """A DEF'd ElevationGrid with a smooth height field, sometimes coloured."""
    cells = int(max(16, min(60_000, budget / 12)))
    nx = int(max(2, min(500, math.sqrt(cells) * rng.uniform(0.7, 1.4))))
    nz = max(2, cells // nx)
    x, z = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, nz))
    h = np.zeros_like(x)
    for _ in range(5):
        h += rng.uniform(0.1, 3.0) * np.sin(x * rng.uniform(1, 12) + rng.uniform(0, 6))
        h *= 0.8 + 0.2 * np.cos(z * rng.uniform(1, 9))
    out = [f"DEF {name} ElevationGrid {{\n"]
    out.append(f"        xDimension {nx}\n        zDimension {nz}\n")
    out.append(f"        xSpacing {num(rng.uniform(0.1, 2), style)}\n")
    out.append(f"        zSpacing {num(rng.uniform(0.1, 2), style)}\n")
    out.append("        solid FALSE\n        creaseAngle 1.2\n        height [\n")
    out.append(format_vectors(h.reshape(-1, 1), style, "          "))
    out.append("        ]\n")
    if rng.rand() < 0.4:
        col = np.stack([0.2 + 0.1 * np.tanh(h), 0.4 + 0.3 * np.tanh(h), 0.1 + 0.0 * h], -1)
        out.append("        color Color { color [\n")
        out.append(format_vectors(col.reshape(-1, 3), style, "          ", "%.3g"))
        out.append("        ] }\n")
    out.append("      }")
    return "".join(out)


def indexed_line_set(name: str, budget: int, rng: np.random.RandomState, style: Style) -> str:
    """A DEF'd IndexedLineSet of a few helices / random walks."""
    total = int(max(8, min(30_000, budget / 40)))
    lines = int(rng.randint(1, 12))
    per = max(2, total // lines)
    pts_list: list[FloatArray] = []
    for _ in range(lines):
        if rng.rand() < 0.5:
            t = np.linspace(0, rng.uniform(4, 30), per)
            r = rng.uniform(0.2, 2)
            pts_list.append(np.stack([r * np.cos(t), t * 0.05, r * np.sin(t)], -1))
        else:
            pts_list.append(np.cumsum(rng.normal(0, 0.1, size=(per, 3)), axis=0))
    pts = np.concatenate(pts_list)
    polylines = [np.arange(i * per, (i + 1) * per, dtype=np.int64) for i in range(lines)]
    ind = "          "
    out = [f"DEF {name} IndexedLineSet {{\n"]
    out.append("        coord Coordinate { point [\n" + format_vectors(pts, style, ind))
    out.append("        ] }\n")
    if rng.rand() < 0.5:
        col = rng.uniform(0, 1, size=(lines, 3))
        out.append("        colorPerVertex FALSE\n        color Color { color [\n")
        out.append(format_vectors(col, style, ind, "%.3g") + "        ] }\n")
    out.append("        coordIndex [\n" + format_polylines(polylines, style, ind) + "        ]\n")
    out.append("      }")
    return "".join(out)


def point_set(name: str, budget: int, rng: np.random.RandomState, style: Style) -> str:
    """A DEF'd PointSet (scan-like point cloud) with per-point colours."""
    n = int(max(4, min(40_000, budget / 45)))
    pts = rng.normal(0, 1, size=(n, 3)) * rng.uniform(0.5, 5, 3)
    col = np.clip(0.5 + 0.2 * pts / np.abs(pts).max(), 0, 1)
    ind = "          "
    return (
        f"DEF {name} PointSet {{\n"
        "        coord Coordinate { point [\n" + format_vectors(pts, style, ind) + "        ] }\n"
        "        color Color { color [\n"
        + format_vectors(col, style, ind, "%.3g")
        + "        ] }\n      }"
    )


GEOMETRY = (
    (indexed_face_set, 0.72),
    (elevation_grid, 0.12),
    (indexed_line_set, 0.08),
    (point_set, 0.08),
)


def transform_fields(rng: np.random.RandomState, style: Style, spread: float) -> str:
    """translation / rotation / scale of a Transform, as exporters write them."""
    t = rng.uniform(-spread, spread, 3)
    parts = [f"translation {vec(t, style)}"]
    if rng.rand() < 0.7:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        parts.append(f"rotation {vec(axis, style)} {num(rng.uniform(-3.1, 3.1), style)}")
    if rng.rand() < 0.4:
        parts.append(f"scale {vec(np.full(3, rng.uniform(0.2, 3)), style)}")
    return " ".join(parts)


def part(state: WorldState, budget: int, rng: np.random.RandomState) -> str:
    """One DEF'd Transform holding a Shape (new geometry, or USE of earlier nodes)."""
    style = STYLES[rng.randint(len(STYLES))]
    state.part_count += 1
    k = state.part_count
    name = f"Part_{k:04d}" if rng.rand() < 0.7 else f"Object{k:02d}-FACES"
    header = f"  DEF {name} Transform {{ {transform_fields(rng, style, 50.0)}\n    children [\n"
    if state.appearances and rng.rand() < 0.3:
        app = f"USE {state.appearances[rng.randint(len(state.appearances))]}"
    else:
        app_name = f"App_{k:04d}"
        app = appearance(app_name, rng, style)
        state.appearances.append(app_name)
    if state.geometries and rng.rand() < 0.12:
        geo = f"USE {state.geometries[rng.randint(len(state.geometries))]}"
    else:
        choice = rng.rand()
        acc = 0.0
        writer = GEOMETRY[0][0]
        for fn, p in GEOMETRY:
            acc += p
            if choice < acc:
                writer = fn
                break
        geo_name = f"Geo_{k:04d}"
        geo = writer(geo_name, budget, rng, style)
        state.geometries.append(geo_name)
    shape = f"    Shape {{\n      appearance {app}\n      geometry {geo}\n    }}\n"
    return header + shape + "    ]\n  }\n"


def marker_instance(k: int, rng: np.random.RandomState) -> str:
    """An instance of the Marker PROTO."""
    pos = fixed(rng.uniform(-60, 60, 3), 3)
    col = fixed(rng.uniform(0, 1, 3), 2)
    size = f"{rng.uniform(0.2, 2):.2f}"
    return f'  Marker {{ position {pos} color {col} size {size} label "marker {k}" }}\n'


def strip_instance(rng: np.random.RandomState) -> str:
    """An instance of the Strip PROTO (an MFVec3f and MFInt32 passed through IS)."""
    n = int(rng.randint(6, 40))
    t = np.linspace(0, 6.28, n)
    pts = np.stack([np.cos(t) * 5, np.sin(3 * t), np.sin(t) * 5], -1) + rng.uniform(-40, 40, 3)
    style = STYLES[rng.randint(len(STYLES))]
    points = format_vectors(pts, style, "      ")
    index = format_polylines([np.append(np.arange(n), 0)], style, "      ")
    col = fixed(rng.uniform(0, 1, 3), 2)
    return (
        f"  Strip {{\n    color {col}\n    points [\n{points}    ]\n"
        f"    index [\n{index}    ]\n  }}\n"
    )


# ----------------------------------------------------------------------------- world sections

PROTOS = """\
PROTO Marker [
  field SFVec3f position 0 0 0
  exposedField SFColor color 1 0 0
  field SFFloat size 0.5
  field SFString label ""
]
{
  Transform {
    translation IS position
    children [
      Shape {
        appearance Appearance { material Material { diffuseColor IS color } }
        geometry Sphere { radius IS size }
      }
    ]
  }
}

PROTO Strip [
  field MFVec3f points [ ]
  field MFInt32 index [ ]
  exposedField SFColor color 1 1 1
]
{
  Shape {
    appearance Appearance { material Material { emissiveColor IS color } }
    geometry IndexedLineSet {
      coord Coordinate { point IS points }
      coordIndex IS index
    }
  }
}

"""


def header(size_bytes: int, seed: int) -> str:
    """Header line, comments, PROTOs and the world-level bindable nodes."""
    title = f"Benchmark world ({size_bytes / MB:g} MB)"
    return (
        "#VRML V2.0 utf8\n"
        f"# Synthetic geometry-heavy world: target {size_bytes} bytes, seed {seed}.\n"
        "# Generated by vrmltools bench/gen_worlds.py for the reader/writer benchmark.\n\n"
        f"{PROTOS}"
        "WorldInfo {\n"
        f'  title "{title}"\n'
        f'  info [ "generated by bench/gen_worlds.py", "seed {seed}",\n'
        '    "Gr\u00fc\u00dfe \u2013 utf8" ]\n'
        "}\n"
        'NavigationInfo { type [ "EXAMINE", "ANY" ] headlight TRUE speed 4\n'
        "  avatarSize [ 0.25 1.6 0.75 ] }\n"
        "DEF Cam_Overview Viewpoint { position 0 40 160 orientation 1 0 0 -0.245\n"
        '  description "Overview" }\n'
        "DEF Cam_Close Viewpoint { position 12.5 3 30 orientation 0 1 0 .3927 fieldOfView 0.6\n"
        '  description "Close" }\n'
        "Background {\n  skyColor [ 0.1 0.2 0.5, 0.4 0.6 0.9, 0.8 0.9 1 ]\n"
        "  skyAngle [ 1.2, 1.57 ]\n"
        "  groundColor [ 0.2 0.15 0.1, 0.4 0.35 0.3 ]\n  groundAngle [ 1.57 ]\n}\n"
        "DirectionalLight { direction -0.5 -1 -0.3 intensity 0.8 }\n"
        "PointLight { location 0 30 0 radius 200 attenuation 1 0 0 color 1 0.95 0.9 }\n\n"
    )


def animation(rng: np.random.RandomState, groups: int) -> str:
    """Animated beacons plus TimeSensor / interpolators and their ROUTEs."""
    out: list[str] = ["# ---- animation\n"]
    routes: list[str] = []
    for g in range(groups):
        pos = fixed(rng.uniform(-50, 50, 3), 2)
        out.append(f"DEF Beacon_{g} Transform {{ translation {pos}\n  children [\n")
        out.append(marker_instance(g, rng))
        out.append("  ]\n}\n")
        keys = int(rng.randint(20, 200))
        key = np.linspace(0, 1, keys)
        out.append(
            f"DEF Clock_{g} TimeSensor {{ cycleInterval {rng.uniform(2, 30):.1f} loop TRUE }}\n"
        )
        path = np.stack(
            [np.cos(key * 6.2832) * 20, np.sin(key * 12.566) * 3 + 5, np.sin(key * 6.2832) * 20], -1
        )
        style = STYLES[g % len(STYLES)]
        out.append(f"DEF Mover_{g} PositionInterpolator {{\n  key [\n")
        out.append(format_vectors(key.reshape(-1, 1), style, "    "))
        out.append("  ]\n  keyValue [\n" + format_vectors(path, style, "    ") + "  ]\n}\n")
        rot = np.stack([np.zeros(keys), np.ones(keys), np.zeros(keys), key * 6.2832], -1)
        out.append(f"DEF Spinner_{g} OrientationInterpolator {{\n  key [\n")
        out.append(format_vectors(key.reshape(-1, 1), style, "    "))
        out.append("  ]\n  keyValue [\n" + format_vectors(rot, style, "    ") + "  ]\n}\n")
        routes += [
            f"ROUTE Clock_{g}.fraction_changed TO Mover_{g}.set_fraction",
            f"ROUTE Clock_{g}.fraction_changed TO Spinner_{g}.set_fraction",
            f"ROUTE Mover_{g}.value_changed TO Beacon_{g}.set_translation",
            f"ROUTE Spinner_{g}.value_changed TO Beacon_{g}.set_rotation",
        ]
    routes.append("ROUTE Spinner_0.value_changed TO Zone_000.set_rotation")
    return "".join(out) + "\n" + "\n".join(routes) + "\n"


def zone_open(z: int, rng: np.random.RandomState) -> str:
    """Open a DEF'd grouping Transform (closed by ZONE_CLOSE)."""
    t = " ".join(f"{v:g}" for v in (rng.randint(-200, 200, 3) * 0.5).tolist())
    return f"DEF Zone_{z:03d} Transform {{\n  translation {t}\n  children [\n"


ZONE_CLOSE = "  ]\n}\n"


def generate(size_bytes: int, seed: int = 1) -> str:
    """Return a valid VRML97 world of about ``size_bytes`` bytes (UTF-8), deterministically."""
    rng = np.random.RandomState(seed)
    head = header(size_bytes, seed)
    groups = int(min(12, 1 + size_bytes // (4 * MB)))
    tail = animation(np.random.RandomState(seed + 7919), groups)
    fixed = len(head.encode()) + len(tail) + len(ZONE_CLOSE)
    chunks: list[str] = [head]
    used = fixed
    state = WorldState()
    zone, in_zone, zone_left = 0, False, 0
    typical = int(min(150_000, max(2_000, size_bytes / 400)))
    while size_bytes - used > max(600, size_bytes // 400):
        if not in_zone or zone_left <= 0:
            if in_zone:
                chunks.append(ZONE_CLOSE)
                used += len(ZONE_CLOSE)
            text = zone_open(zone, rng)
            zone, in_zone, zone_left = zone + 1, True, int(rng.randint(4, 16))
            chunks.append(text)
            used += len(text)
        remaining = size_bytes - used
        # heavy-tailed object sizes: many small parts, a few big meshes
        budget = int(min(remaining * 0.35, typical * min(20.0, rng.lognormal(-0.3, 1.1))))
        if remaining < 3_000 or rng.rand() < 0.03:
            text = marker_instance(state.part_count, rng) if rng.rand() < 0.6 else ""
            text = text or strip_instance(rng)
        else:
            text = part(state, max(budget, 500), rng)
        zone_left -= 1
        chunks.append(text)
        used += len(text)
    if not in_zone:
        chunks.append(zone_open(0, rng))
    chunks.append(ZONE_CLOSE)
    chunks.append(tail)
    return "".join(chunks)


def world_name(size_mb: float) -> str:
    """File name of the world of ``size_mb`` MB, e.g. ``world_5mb.wrl``."""
    return f"world_{size_mb:g}mb.wrl"


def write_world(size_mb: float, out_dir: Path, seed: int = 1) -> Path:
    """Generate one world into ``out_dir`` and return its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / world_name(size_mb)
    path.write_bytes(generate(int(size_mb * MB), seed).encode("utf-8"))
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: generate worlds of the requested sizes."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--size-mb", type=float, nargs="+", default=[5.0, 20.0, 50.0])
    ap.add_argument("-o", "--out-dir", type=Path, default=Path(__file__).parent / "worlds")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sha256", action="store_true", help="print the sha256 of each file")
    args = ap.parse_args(argv)
    for size in args.size_mb:
        path = write_world(size, args.out_dir, args.seed)
        data = path.read_bytes()
        line = f"{path}  {len(data)} bytes ({len(data) / (size * MB) - 1:+.1%} of target)"
        if args.sha256:
            line += f"  sha256 {hashlib.sha256(data).hexdigest()}"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
