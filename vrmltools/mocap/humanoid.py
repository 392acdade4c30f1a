"""Writing a :class:`~vrmltools.mocap.skeletons.HanimSkeleton` as an H-Anim 1.1 humanoid.

``humanoid_scene(Figure(skeleton))`` gives a :class:`~vrmltools.model.scene.Scene` holding

* the PROTO declarations of Humanoid, Joint, Segment and Site (package file
  ``hanim_protos.wrl``, H-Anim 1.1 interfaces as in ``../shared/spec/hanim-1.1.md`` §1);
* one ``Humanoid`` (``version "1.1"``) whose ``humanoidBody`` is the Joint tree, each Joint
  ``DEF <prefix><name>`` (prefix ``hanim_``) holding its Segment first, then its child Joints;
  each Segment carries a cylinder per bone (to each child joint and End Site) and a ``Site``
  at each End Site, named after the standard tip when it ends its chain (``l_forefoot_tip``
  at a toe, ``l_middle_distal_tip`` at CMU's one finger: ``spec.hanim.chain_tip``), else
  ``<segment>_tip``; ``joints``, ``segments`` and ``sites`` list them all (USE);
* one ``TimeSensor`` (``loop TRUE``, the clip's length), one ``OrientationInterpolator`` per
  animated joint and a ``PositionInterpolator`` on HumanoidRoot's ``translation``, with a key
  for every frame (keys ``i / (n - 1)``), and the ROUTEs between them.

Joint ``center`` values are absolute rest-pose positions in metres and Joint ``translation``
is 0 except on HumanoidRoot (H-Anim 1.1 default pose, ``hanim-1.1.md`` §2 rule 9), so FK of
the written tree with VRML Transform semantics is ``skeletons.hanim_forward_kinematics``.
Values are rounded to ``decimals`` places (default 6: a micrometre, a microradian).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from importlib.resources import files

import numpy as np

from vrmltools.mocap.skeletons import HanimSkeleton, segment_names
from vrmltools.model.names import as_name
from vrmltools.model.scene import Node, ProtoDeclaration, Route, Scene, Statement
from vrmltools.spec import hanim
from vrmltools.syntax.reader import parse

HANIM_PREFIX = "hanim_"
BONE_MIN_M = 0.001  # bones shorter than this (zero OFFSETs) get no cylinder
SKIN_COLOR = (0.8, 0.6, 0.45)
ROOT = "HumanoidRoot"
STILL_RAD = 1e-6  # a joint turning less than this over the clip is written without animation


@dataclass(frozen=True)
class Figure:
    """One humanoid to write.

    ``tag`` starts every DEF name (``"a_"`` gives ``a_hanim_l_knee``), so several figures can
    share a file.  ``animate`` names the joints that get an interpolator (default: every
    joint whose rotation changes); the others keep their first-frame rotation.  The root
    ``translation`` is always animated.  ``placement`` is the Humanoid's ``translation``.
    """

    skeleton: HanimSkeleton
    name: str = "humanoid"
    tag: str = ""
    placement: tuple[float, float, float] = (0.0, 0.0, 0.0)
    animate: Collection[str] | None = None
    info: Sequence[str] = ()
    color: tuple[float, float, float] = SKIN_COLOR
    decimals: int = 6

    @property
    def prefix(self) -> str:
        return self.tag + HANIM_PREFIX

    def anim_name(self, what: str) -> str:
        return as_name(f"{self.tag}anim_{what}")


@dataclass
class HumanoidParts:
    """The statements of one figure: the Humanoid, its clock, interpolators and ROUTEs."""

    humanoid: Node
    clock: Node
    interpolators: list[Node] = field(default_factory=list)
    routes: list[Route] = field(default_factory=list)

    @property
    def statements(self) -> list[Statement]:
        return [self.humanoid, self.clock, *self.interpolators, *self.routes]


def hanim_protos() -> list[ProtoDeclaration]:
    """Fresh copies of the H-Anim 1.1 PROTO declarations (from ``hanim_protos.wrl``)."""
    text = files("vrmltools.mocap").joinpath("hanim_protos.wrl").read_text(encoding="utf-8")
    return [s for s in parse(text).statements if isinstance(s, ProtoDeclaration)]


def humanoid_scene(figure: Figure, comments: Sequence[str] = ()) -> Scene:
    """A world holding one figure, the PROTOs and a Viewpoint in front of it (+Z)."""
    parts = humanoid_parts(figure)
    viewpoint = Node(
        "Viewpoint",
        {"position": (0.0, 1.0, 4.0), "description": "front"},
    )
    statements: list[Statement] = [*hanim_protos(), viewpoint, *parts.statements]
    return Scene(statements, comments=list(comments))


def humanoid_parts(figure: Figure) -> HumanoidParts:
    """The Humanoid node (joint tree, segments, sites) and its animation."""
    skeleton = figure.skeleton
    rotations = _rounded(skeleton.sfrotations(), figure.decimals)
    animated = animated_joints(figure, rotations)
    appearance = Node(
        "Appearance",
        {"material": Node("Material", {"diffuseColor": figure.color})},
        name=figure.tag + "skin",
    )
    builder = _TreeBuilder(figure, rotations, animated, appearance)
    root = builder.joint(0)
    humanoid = Node(
        "Humanoid",
        {
            "name": figure.name,
            "version": "1.1",
            "info": ["humanoidVersion=1.1", *figure.info],
            "translation": tuple(float(v) for v in figure.placement),
            "humanoidBody": [root],
            "joints": builder.joints,
            "segments": builder.segments,
            "sites": builder.sites,
        },
        name=figure.prefix + "humanoid",
    )
    parts = HumanoidParts(humanoid, _clock(figure))
    _animate(figure, parts, builder.joints, rotations, animated)
    return parts


def animated_joints(figure: Figure, rotations: np.ndarray) -> list[int]:
    """Indices of the joints that get an OrientationInterpolator."""
    names = figure.skeleton.names
    if figure.animate is not None:
        unknown = set(figure.animate) - set(names)
        if unknown:
            raise ValueError(f"no such joints to animate: {sorted(unknown)}")
        return [j for j, n in enumerate(names) if n in figure.animate]
    return moving_joints(figure.skeleton)


def moving_joints(skeleton: HanimSkeleton) -> list[int]:
    """Joints whose rotation turns by more than ``STILL_RAD`` from the first frame's."""
    q = skeleton.rotations
    cos_half = np.abs(np.einsum("fjk,jk->fj", q, q[0]))
    turned = 2 * np.arccos(np.clip(cos_half, 0.0, 1.0)).max(axis=0, initial=0.0)
    return [int(j) for j in np.flatnonzero(turned > STILL_RAD)]


def channel_count(figure: Figure) -> int:
    """Interpolators the figure is written with: animated joints plus the root position."""
    rotations = _rounded(figure.skeleton.sfrotations(), figure.decimals)
    return len(animated_joints(figure, rotations)) + 1


# --- the joint tree -----------------------------------------------------------------------


class _TreeBuilder:
    """Builds Joint nodes depth first, collecting joints, segments and sites in order."""

    def __init__(
        self, figure: Figure, rotations: np.ndarray, animated: list[int], appearance: Node
    ) -> None:
        self.figure = figure
        self.skeleton = figure.skeleton
        self.rotations = rotations
        self.animated = set(animated)
        self.appearance = appearance
        self.segment_of = segment_names()
        self.joints: list[Node] = []
        self.segments: list[Node] = []
        self.sites: list[Node] = []

    def joint(self, j: int) -> Node:
        hj = self.skeleton.joints[j]
        node = Node("Joint", {"name": hj.name, "center": self.vector(hj.center)})
        node.name = as_name(self.figure.prefix + hj.name)
        first = tuple(float(v) for v in self.rotations[0, j])
        if j not in self.animated and first != (0.0, 0.0, 1.0, 0.0):
            node.fields["rotation"] = first
        if j == 0:
            node.fields["translation"] = self.vector(self.skeleton.translation[0])
        self.joints.append(node)
        children = [self.segment(j)]
        children += [self.joint(c) for c, cj in enumerate(self.skeleton.joints) if cj.parent == j]
        node.fields["children"] = children
        return node

    def segment(self, j: int) -> Node:
        hj = self.skeleton.joints[j]
        name = self.segment_of.get(hj.name, hj.name + "_segment")
        below = [c.center for c in self.skeleton.joints if c.parent == j]
        sites = [
            self.site(self.site_name(hj.name, name, k, leaf=not below), point)
            for k, point in enumerate(hj.end_sites)
        ]
        ends = below + list(hj.end_sites)
        shapes = [self.bone(hj.center, end) for end in ends]
        if hj.name == "skullbase":
            shapes.append(self.head(hj.center))
        node = Node("Segment", {"name": name, "children": [*filter(None, shapes), *sites]})
        node.name = as_name(self.figure.prefix + name)
        self.segments.append(node)
        return node

    def site_name(self, joint: str, segment: str, k: int, leaf: bool) -> str:
        """The one End Site of a joint that ends its chain is the chain's standard tip
        (``chain_tip``: a hand that stops at the middle phalanx ends in the finger tip);
        any other is ``<segment>_tip`` (``_2``, ``_3`` for a second and third)."""
        tip = hanim.chain_tip(joint) if leaf and k == 0 else None
        if tip is not None and all(site["name"] != tip for site in self.sites):
            return tip
        return f"{segment}_tip" + (f"_{k + 1}" if k else "")

    def site(self, name: str, point: np.ndarray) -> Node:
        node = Node("Site", {"name": name, "translation": self.vector(point)})
        node.name = as_name(self.figure.prefix + name)
        self.sites.append(node)
        return node

    def bone(self, start: np.ndarray, end: np.ndarray) -> Node | None:
        """A cylinder from ``start`` to ``end`` (a Cylinder stands on +Y, so turn +Y onto it)."""
        along = np.asarray(end) - np.asarray(start)
        length = float(np.linalg.norm(along))
        if length < BONE_MIN_M:
            return None
        radius = round(min(0.04, max(0.008, 0.12 * length)), 3)
        length = round(length, self.figure.decimals)
        return Node(
            "Transform",
            {
                "translation": self.vector((np.asarray(start) + np.asarray(end)) / 2),
                "rotation": _rotation_from_y(along / length, self.figure.decimals),
                "children": [self.shape(Node("Cylinder", {"radius": radius, "height": length}))],
            },
        )

    def head(self, center: np.ndarray) -> Node:
        return Node(
            "Transform",
            {
                "translation": self.vector(np.asarray(center) + np.array([0.0, 0.07, 0.0])),
                "children": [self.shape(Node("Sphere", {"radius": 0.09}))],
            },
        )

    def shape(self, geometry: Node) -> Node:
        return Node("Shape", {"appearance": self.appearance, "geometry": geometry})

    def vector(self, values: np.ndarray | Sequence[float]) -> tuple[float, ...]:
        return tuple(float(v) for v in _rounded(np.asarray(values), self.figure.decimals))


def _rotation_from_y(direction: np.ndarray, decimals: int) -> tuple[float, ...]:
    """The SFRotation turning +Y onto the unit vector ``direction``."""
    y = np.array([0.0, 1.0, 0.0])
    axis = np.cross(y, direction)
    sin, cos = float(np.linalg.norm(axis)), float(direction @ y)
    if sin < 1e-9:
        return (0.0, 0.0, 1.0, 0.0) if cos > 0 else (1.0, 0.0, 0.0, float(np.pi))
    value = np.append(axis / sin, np.arctan2(sin, cos))
    return tuple(float(v) for v in _rounded(value, decimals))


# --- animation ----------------------------------------------------------------------------


def _clock(figure: Figure) -> Node:
    skeleton = figure.skeleton
    length = max(skeleton.n_frames - 1, 1) * skeleton.frame_time
    return Node(
        "TimeSensor",
        {"cycleInterval": float(round(length, 9)), "loop": True},
        name=figure.anim_name("clock"),
    )


def frame_keys(n_frames: int) -> np.ndarray:
    """``i / (n - 1)`` for every frame, rounded to a millionth of the cycle or finer."""
    if n_frames == 1:
        return np.zeros(1)
    decimals = max(6, len(str(n_frames)) + 3)
    return _rounded(np.arange(n_frames) / (n_frames - 1), decimals)


def _animate(
    figure: Figure,
    parts: HumanoidParts,
    joints: list[Node],
    rotations: np.ndarray,
    animated: list[int],
) -> None:
    skeleton = figure.skeleton
    keys = frame_keys(skeleton.n_frames)
    translation = _rounded(skeleton.translation, figure.decimals)
    targets = [(0, "PositionInterpolator", "translation", translation)]
    targets += [(j, "OrientationInterpolator", "rotation", rotations[:, j]) for j in animated]
    for j, kind, field_name, values in targets:
        what = f"{skeleton.names[j]}_{field_name}"
        interpolator = Node(kind, {"key": keys, "keyValue": values}, name=figure.anim_name(what))
        parts.interpolators.append(interpolator)
        parts.routes += drive(parts.clock, interpolator, joints[j], "set_" + field_name)


def drive(clock: Node, interpolator: Node, target: Node, event_in: str) -> list[Route]:
    """``clock.fraction_changed -> interpolator.set_fraction``, ``value_changed -> target``."""
    assert clock.name and interpolator.name and target.name, "ROUTEs need DEF names"
    return [
        Route(
            clock.name,
            "fraction_changed",
            interpolator.name,
            "set_fraction",
            source_node=clock,
            target_node=interpolator,
        ),
        Route(
            interpolator.name,
            "value_changed",
            target.name,
            event_in,
            source_node=interpolator,
            target_node=target,
        ),
    ]


def _rounded(values: np.ndarray, decimals: int) -> np.ndarray:
    """Rounded, with -0 made 0 (so the text never says ``-0``)."""
    return np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0
