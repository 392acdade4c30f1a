"""The paper-sized benchmark scene: 99 animated channels, 60 s at 30 frames/s.

The paper's example ("Lovely Mimi") is one minute long with 99 channels: four characters
with 29, 23, 21 and 11 channels, 12 channels on other objects (slippers, a kettle...) and,
to make up the 99, 3 on a moving Viewpoint and a light.  :func:`paper_scene` builds such a
world from the CMU clips in ``../shared/mocap``:

* four H-Anim 1.1 humanoids (:mod:`vrmltools.mocap.humanoid`) 2, 5, 12 and 30 m in front of
  the Viewpoint's starting position, facing it; a character's channels are its root
  PositionInterpolator plus one OrientationInterpolator per joint of a subset, taken in
  ``JOINT_PRIORITY`` order (coarse to fine, like Levels of Articulation).  The Daz clips move
  17 joints, so the 21-channel figure also carries 3 constant channels (static channels are
  real: a compressor should drop them);
* 12 object channels, 3 each of position, orientation, colour and scalar (``OBJECTS``);
* the Viewpoint's position and orientation, and a PointLight's intensity.

Every channel has a key per frame (1801 keys, 0 to 60 s), and every chain is
``TimeSensor (loop TRUE, 60 s) -> interpolator -> target``.  A clip shorter than the scene
plays forward and back (ping-pong), so the motion never jumps.  The object motions are
smooth periodic functions of time.  The output depends only on the clips and the code: no
clock, no randomness, so the same inputs give the same bytes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vrmltools.mocap.bvh import read_bvh
from vrmltools.mocap.convert import Options, convert_bvh, start_placement
from vrmltools.mocap.humanoid import (
    Figure,
    HumanoidParts,
    drive,
    frame_keys,
    hanim_protos,
    humanoid_parts,
)
from vrmltools.mocap.skeletons import HanimSkeleton
from vrmltools.model.scene import Node, Route, Scene, Statement

DURATION_S = 60.0
FPS = 30.0
EYE = (0.0, 1.2, 0.0)  # the Viewpoint's starting position; it looks along -Z


@dataclass(frozen=True)
class Character:
    """One humanoid: its clip, channel count and place (metres, degrees off the view axis)."""

    clip: str
    channels: int
    distance: float
    bearing: float
    start_s: float  # where in the (lead-in trimmed) clip it starts
    color: tuple[float, float, float]


CHARACTERS = (
    Character("01_03", 29, 2.0, -10.0, 0.0, (0.85, 0.55, 0.45)),
    Character("131_02", 23, 5.0, 12.0, 0.0, (0.45, 0.6, 0.85)),
    Character("14_08", 21, 12.0, -8.0, 0.0, (0.5, 0.8, 0.5)),
    Character("02_01", 11, 30.0, 4.0, 0.0, (0.8, 0.75, 0.4)),
)

# The order in which joints get channels (HumanoidRoot's rotation first; its position is
# always a channel).  Joints a skeleton lacks are passed over.
JOINT_PRIORITY = (
    "HumanoidRoot",
    "l_hip",
    "r_hip",
    "l_knee",
    "r_knee",
    "vl1",
    "l_shoulder",
    "r_shoulder",
    "l_elbow",
    "r_elbow",
    "skullbase",
    "l_ankle",
    "r_ankle",
    "vt1",
    "vl5",
    "vc7",
    "l_wrist",
    "r_wrist",
    "vc4",
    "l_sternoclavicular",
    "r_sternoclavicular",
    "l_midtarsal",
    "r_midtarsal",
    "l_middle0",
    "r_middle0",
    "l_thumb1",
    "r_thumb1",
    "l_middle1",
    "r_middle1",
    "l_thumb2",
    "r_thumb2",
    "l_index1",
    "r_index1",
)


def joint_subset(skeleton: HanimSkeleton, rotations: int) -> list[str]:
    """The first ``rotations`` joints of ``JOINT_PRIORITY`` that the skeleton has."""
    present = [name for name in JOINT_PRIORITY if name in skeleton.names]
    if len(present) < rotations:
        raise ValueError(
            f"the {skeleton.family} skeleton has {len(present)} joints for channels, "
            f"{rotations} wanted"
        )
    return present[:rotations]


def ping_pong(skeleton: HanimSkeleton, start: int, n_frames: int) -> HanimSkeleton:
    """``n_frames`` frames from ``start``, playing the clip forward and back as needed."""
    last = skeleton.n_frames - 1
    if last < 1:
        index = np.zeros(n_frames, dtype=np.intp)
    else:
        phase = (np.arange(n_frames) + start) % (2 * last)
        index = np.where(phase <= last, phase, 2 * last - phase)
    return replace(
        skeleton, rotations=skeleton.rotations[index], translation=skeleton.translation[index]
    )


# --- non-character objects ------------------------------------------------------------------

Signal = Callable[[np.ndarray], np.ndarray]  # times (n,) in seconds -> keyValues


@dataclass(frozen=True)
class Channel:
    """An animated field of a scene object (``target`` is a DEF name)."""

    target: str
    field: str
    kind: str  # the interpolator node type
    values: Signal


def _wave(t: np.ndarray, period: float) -> np.ndarray:
    """0..1..0 once per ``period`` (every period divides 60 s, so the loop is seamless)."""
    return 0.5 - 0.5 * np.cos(2 * math.pi * t / period)


def _move(base: Sequence[float], swing: Sequence[float], period: float) -> Signal:
    return lambda t: np.asarray(base) + _wave(t, period)[:, None] * np.asarray(swing)


def _turn(axis: Sequence[float], angle: float, period: float) -> Signal:
    return lambda t: np.column_stack([np.tile(axis, (t.size, 1)), angle * _wave(t, period)])


def _fade(a: Sequence[float], b: Sequence[float], period: float) -> Signal:
    return lambda t: np.asarray(a) + _wave(t, period)[:, None] * (np.asarray(b) - np.asarray(a))


def _level(low: float, high: float, period: float) -> Signal:
    return lambda t: low + (high - low) * _wave(t, period)


POSITION, ORIENTATION = "PositionInterpolator", "OrientationInterpolator"
COLOR, SCALAR = "ColorInterpolator", "ScalarInterpolator"
OBJECTS = (  # 3 position, 3 orientation, 3 colour, 3 scalar channels
    Channel("slipper_l", "translation", POSITION, _move((-0.5, 0.03, -1.2), (0.3, 0, 0.2), 6)),
    Channel("slipper_r", "translation", POSITION, _move((-0.2, 0.03, -1.3), (0.3, 0, -0.2), 5)),
    Channel("ball", "translation", POSITION, _move((1.2, 0.12, -3.0), (0, 0.8, 0), 2)),
    Channel("slipper_l", "rotation", ORIENTATION, _turn((0, 1, 0), 1.2, 6)),
    Channel("slipper_r", "rotation", ORIENTATION, _turn((0, 1, 0), -1.0, 5)),
    Channel("kettle", "rotation", ORIENTATION, _turn((0, 0, 1), 0.9, 10)),
    Channel("kettle_material", "diffuseColor", COLOR, _fade((0.7, 0.7, 0.75), (0.9, 0.2, 0.1), 20)),
    Channel("lamp_material", "emissiveColor", COLOR, _fade((0.2, 0.2, 0.1), (1, 0.9, 0.5), 12)),
    Channel("ball_material", "diffuseColor", COLOR, _fade((0.1, 0.3, 0.9), (0.9, 0.9, 0.1), 4)),
    Channel("lamp_material", "transparency", SCALAR, _level(0.0, 0.5, 15)),
    Channel("steam_material", "transparency", SCALAR, _level(0.3, 1.0, 3)),
    Channel("ball_material", "shininess", SCALAR, _level(0.1, 0.9, 4)),
)
CAMERA = (  # the other 3: the Viewpoint moving and turning, a light dimming
    Channel("camera", "position", POSITION, _move(EYE, (0.4, 0.1, 0), 20)),
    Channel("camera", "orientation", ORIENTATION, _turn((0, 1, 0), 0.15, 30)),
    Channel("lamp_light", "intensity", SCALAR, _level(0.4, 1.0, 12)),
)


def _shape(geometry: Node, material: Node) -> Node:
    return Node(
        "Shape", {"appearance": Node("Appearance", {"material": material}), "geometry": geometry}
    )


def _material(name: str | None, color: tuple[float, float, float], **more: float) -> Node:
    return Node("Material", {"diffuseColor": color, **more}, name=name)


def _transform(name: str | None, at: Sequence[float], *children: Node) -> Node:
    return Node(
        "Transform", {"translation": tuple(map(float, at)), "children": list(children)}, name=name
    )


def _props() -> list[Node]:
    """The world around the characters: floor, table, slippers, kettle and steam, ball, lamp."""
    pink = _material(None, (0.9, 0.5, 0.6))
    slipper = Node("Box", {"size": (0.1, 0.05, 0.28)})
    kettle = _transform(
        "kettle",
        (0.6, 0.84, -1.6),
        _shape(
            Node("Cylinder", {"radius": 0.09, "height": 0.18}),
            _material("kettle_material", (0.7, 0.7, 0.75)),
        ),
        _transform(
            None,
            (0.0, 0.16, 0.0),
            _shape(
                Node("Sphere", {"radius": 0.05}),
                _material("steam_material", (1, 1, 1), transparency=0.3),
            ),
        ),
    )
    return [
        _transform(
            None,
            (0.0, -0.05, -20.0),
            _shape(Node("Box", {"size": (80.0, 0.1, 80.0)}), _material(None, (0.55, 0.5, 0.45))),
        ),
        _transform(
            None,
            (0.6, 0.37, -1.6),
            _shape(Node("Box", {"size": (0.8, 0.74, 0.6)}), _material(None, (0.5, 0.35, 0.2))),
        ),
        _transform("slipper_l", (-0.5, 0.03, -1.2), _shape(slipper, pink)),
        _transform("slipper_r", (-0.2, 0.03, -1.3), _shape(slipper, pink)),
        kettle,
        _transform(
            "ball",
            (1.2, 0.12, -3.0),
            _shape(Node("Sphere", {"radius": 0.12}), _material("ball_material", (0.1, 0.3, 0.9))),
        ),
        _transform(
            "lamp",
            (-1.2, 1.4, -2.5),
            _shape(
                Node("Cone", {"bottomRadius": 0.2, "height": 0.25}),
                _material("lamp_material", (0.9, 0.85, 0.6)),
            ),
        ),
        Node(
            "PointLight",
            {"location": (-1.2, 1.3, -2.5), "intensity": 0.4, "radius": 40.0},
            name="lamp_light",
        ),
    ]


def _channel_parts(
    channels: Sequence[Channel], clock: Node, nodes: dict[str, Node], n_frames: int, fps: float
) -> tuple[list[Node], list[Route]]:
    keys = frame_keys(n_frames)
    times = np.arange(n_frames) / fps
    interpolators, routes = [], []
    for channel in channels:
        values = np.round(np.asarray(channel.values(times), dtype=np.float64), 6) + 0.0
        node = Node(
            channel.kind,
            {"key": keys, "keyValue": values},
            name=f"{channel.target}_{channel.field}",
        )
        interpolators.append(node)
        routes += drive(clock, node, nodes[channel.target], "set_" + channel.field)
    return interpolators, routes


# --- the scene ------------------------------------------------------------------------------


def character_figure(
    character: Character, tag: str, mocap: Path, n_frames: int, fps: float
) -> Figure:
    """The humanoid of one character, placed ``distance`` in front of the Viewpoint."""
    clip = mocap / f"{character.clip}.bvh"
    skeleton = convert_bvh(read_bvh(clip), Options(fps=fps), filename=str(clip)).skeleton
    skeleton = ping_pong(skeleton, round(character.start_s * fps), n_frames)
    bearing = math.radians(character.bearing)
    goal = (
        character.distance * math.sin(bearing),
        0.0,
        EYE[2] - character.distance * math.cos(bearing),
    )
    start = start_placement(skeleton)
    return Figure(
        skeleton,
        name=f"{tag.rstrip('_')}_{character.clip}",
        tag=tag,
        placement=(goal[0] + start[0], 0.0, goal[2] + start[2]),
        animate=joint_subset(skeleton, character.channels - 1),
        info=[f"source={character.clip}.bvh (CMU motion capture, mocap.cs.cmu.edu)"],
        color=character.color,
    )


def paper_scene(
    mocap: str | os.PathLike[str], duration: float = DURATION_S, fps: float = FPS
) -> Scene:
    """The benchmark world (see the module notes) from the clips in the folder ``mocap``."""
    n_frames = round(duration * fps) + 1
    figures = [
        character_figure(c, f"{'abcd'[i]}_", Path(mocap), n_frames, fps)
        for i, c in enumerate(CHARACTERS)
    ]
    parts: list[HumanoidParts] = [humanoid_parts(f) for f in figures]
    for part in parts:
        part.clock.fields["cycleInterval"] = float(duration)
    props = _props()
    camera = Node("Viewpoint", {"position": EYE, "description": "Lovely Mimi"}, name="camera")
    named = {n.name: n for p in [camera, *props] for n in _walk(p) if n.name}
    clock = Node("TimeSensor", {"cycleInterval": float(duration), "loop": True}, name="scene_clock")
    interpolators, routes = _channel_parts([*OBJECTS, *CAMERA], clock, named, n_frames, fps)
    statements: list[Statement] = [
        *hanim_protos(),
        Node(
            "WorldInfo",
            {"title": "Lovely Mimi: a paper-sized benchmark scene", "info": _info(duration, fps)},
        ),
        Node("NavigationInfo", {"type": ["EXAMINE", "ANY"], "headlight": True}),
        Node("Background", {"skyColor": np.array([[0.6, 0.75, 0.9]])}),
        camera,
        Node("DirectionalLight", {"direction": (-0.3, -1.0, -0.5), "intensity": 0.6}),
        *props,
        clock,
        *interpolators,
        *routes,
    ]
    for part in parts:
        statements += part.statements
    comments = [
        " Lovely Mimi: 4 H-Anim 1.1 humanoids and 99 animated channels, 60 s at 30 fps.",
        " Made by vrmltools (corpus/generate_paper_scene.py) from CMU motion capture.",
    ]
    return Scene(statements, comments=comments)


def _info(duration: float, fps: float) -> list[str]:
    counts = ", ".join(f"{c.clip} {c.channels} at {c.distance:g} m" for c in CHARACTERS)
    return [
        f"channels: characters {counts}; objects {len(OBJECTS)}; viewpoint and light {len(CAMERA)}",
        f"duration {duration:g} s at {fps:g} frames/s, a key per frame",
        "motion data: mocap.cs.cmu.edu (created with funding from NSF EIA-0196217)",
    ]


def _walk(node: Node) -> list[Node]:
    out = [node]
    for child in node.child_nodes():
        out += _walk(child)
    return out
