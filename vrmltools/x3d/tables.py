"""What the X3D writer and reader share, as data (ISO/IEC 19775-1 and 19776-1, X3D 3.3).

* ``X3D_NODES`` / ``X3D_FIELDS``: every concrete X3D 3.3 node with its component, level,
  default ``containerField`` and the ones it admits, and its fields with type, default and
  range; generated from the official schema by :mod:`vrmltools.x3d.gen_tables`
  (``x3d_nodes.tsv``, ``x3d_fields.tsv``).
* ``FIELD_RENAMES``: VRML97 field names that X3D changed; event names follow.
* ``ACCESS``: VRML97 interface access words and the X3D ``accessType`` names.
* ``PROFILES``: the profiles that nest (Interchange < Interactive < Immersive) with the component
  levels each provides (19775-1 annexes B, C, E); anything beyond is a ``component`` statement.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib.resources import files

from vrmltools.spec.fieldtypes import FIELD_TYPES, FieldType

X3D_VERSION = "3.3"
DOCTYPE = (
    '<!DOCTYPE X3D PUBLIC "ISO//Web3D//DTD X3D 3.3//EN" '
    '"https://www.web3d.org/specifications/x3d-3.3.dtd">'
)
XSD_LOCATION = "https://www.web3d.org/specifications/x3d-3.3.xsd"
XSI = "http://www.w3.org/2001/XMLSchema-instance"
CLASSIC_HEADER = "#X3D V3.3 utf8"


@dataclass(frozen=True)
class X3dNode:
    name: str
    component: str
    level: int
    container: str  # the default containerField
    statements: bool  # ROUTE and ProtoDeclare may stand among its children
    containers: frozenset[str]  # the containerField values it admits (empty: any)


@dataclass(frozen=True)
class X3dField:
    name: str
    type: str
    default: str
    low: float | None  # minInclusive, if any
    high: float | None  # maxInclusive, if any
    low_exclusive: float | None = None  # minExclusive: values must be above it
    high_exclusive: float | None = None  # maxExclusive: values must be below it


def _rows(name: str) -> list[dict[str, str]]:
    """The rows of a table as dicts by header (tab-separated, no quoting: a split is csv's
    reading of it, at half the cost every run pays)."""
    header, *lines = files("vrmltools.x3d").joinpath(name).read_text("utf-8").splitlines()
    names = header.split("\t")
    return [dict(zip(names, line.split("\t"), strict=True)) for line in lines if line]


def _number(text: str) -> float | None:
    return float(text) if text else None


@cache
def x3d_nodes() -> dict[str, X3dNode]:
    return {
        r["node"]: X3dNode(
            r["node"],
            r["component"],
            int(r["level"] or 1),
            r["containerField"],
            r["statements"] == "1",
            frozenset(r["containerFields"].split()),
        )
        for r in _rows("x3d_nodes.tsv")
    }


@cache
def x3d_fields() -> dict[str, dict[str, X3dField]]:
    table: dict[str, dict[str, X3dField]] = {}
    for r in _rows("x3d_fields.tsv"):
        table.setdefault(r["node"], {})[r["field"]] = X3dField(
            r["field"],
            r["type"],
            r["default"],
            _number(r["min"]),
            _number(r["max"]),
            _number(r["minExclusive"]),
            _number(r["maxExclusive"]),
        )
    return table


# VRML97 (node, field) -> the X3D field name; events follow (set_level -> set_children ...).
FIELD_RENAMES: dict[tuple[str, str], str] = {
    ("LOD", "level"): "children",
    ("Switch", "choice"): "children",
    ("Collision", "collide"): "enabled",
}
FIELD_RENAMES_BACK: dict[tuple[str, str], str] = {
    (node, x3d): vrml for (node, vrml), x3d in FIELD_RENAMES.items()
}


def _event_names(renames: dict[tuple[str, str], str]) -> dict[tuple[str, str], str]:
    events = {}
    for (node, old), new in renames.items():
        events[(node, old)] = new
        events[(node, f"set_{old}")] = f"set_{new}"
        events[(node, f"{old}_changed")] = f"{new}_changed"
    return events


EVENT_RENAMES = _event_names(FIELD_RENAMES)
EVENT_RENAMES_BACK = _event_names(FIELD_RENAMES_BACK)

# Fields whose default means something else in X3D 3.3 than in VRML97: a VRML97 SpotLight's
# beam is twice as wide, an ElevationGrid left without dimensions is empty (X3D's is 2 x 2),
# and a NavigationInfo without type walks (X3D's examines).  The writer writes the VRML97
# default when a VRML97 node leaves one of these out, and the reader sets X3D's when an X3D
# element does, so neither encoding changes what the other meant.
CHANGED_DEFAULTS: dict[str, tuple[str, ...]] = {
    "ElevationGrid": ("height", "xDimension", "zDimension"),
    "NavigationInfo": ("type",),
    "SpotLight": ("beamWidth", "cutOffAngle"),
}

ACCESS: dict[str, str] = {
    "field": "initializeOnly",
    "exposedField": "inputOutput",
    "eventIn": "inputOnly",
    "eventOut": "outputOnly",
}
ACCESS_BACK: dict[str, str] = {x3d: vrml for vrml, x3d in ACCESS.items()}

# Component levels each nesting profile provides (19775-1 V3.3 annexes B, C and E).
_INTERCHANGE = {
    "Core": 1,
    "EnvironmentalEffects": 1,
    "Geometry3D": 2,
    "Grouping": 1,
    "Interpolation": 2,
    "Lighting": 1,
    "Navigation": 1,
    "Networking": 1,
    "Rendering": 3,
    "Shape": 1,
    "Texturing": 2,
    "Time": 1,
}
_INTERACTIVE = {
    **_INTERCHANGE,
    "EnvironmentalSensor": 1,
    "EventUtilities": 1,
    "Geometry3D": 3,
    "Grouping": 2,
    "KeyDeviceSensor": 1,
    "Lighting": 2,
    "Networking": 2,
    "PointingDeviceSensor": 1,
}
_IMMERSIVE = {
    **_INTERACTIVE,
    "Core": 2,
    "EnvironmentalEffects": 2,
    "EnvironmentalSensor": 2,
    "Geometry2D": 1,
    "Geometry3D": 4,
    "KeyDeviceSensor": 2,
    "Navigation": 2,
    "Networking": 3,
    "Scripting": 1,
    "Shape": 2,
    "Sound": 1,
    "Text": 1,
    "Texturing": 3,
}
PROFILES: tuple[tuple[str, dict[str, int]], ...] = (
    ("Interchange", _INTERCHANGE),
    ("Interactive", _INTERACTIVE),
    ("Immersive", _IMMERSIVE),
)
# What statements need: PROTO and EXTERNPROTO declarations are Core level 2.
PROTO_COMPONENT = ("Core", 2)

# --hanim x3d: H-Anim 1.1 PROTO nodes as the X3D H-Anim component's nodes (19775-1 clause 26).
HANIM_NODES: dict[str, str] = {
    "Humanoid": "HAnimHumanoid",
    "Joint": "HAnimJoint",
    "Segment": "HAnimSegment",
    "Site": "HAnimSite",
    "Displacer": "HAnimDisplacer",
}
HANIM_FIELD_RENAMES: dict[tuple[str, str], str] = {("Humanoid", "humanoidBody"): "skeleton"}
HANIM_EVENT_RENAMES = _event_names(HANIM_FIELD_RENAMES)
# X3D 3.3 admits HAnimHumanoid version "1.0" (ISO 19774:2006, which is H-Anim 1.1 as approved)
# and "2.0" (19774:2019); H-Anim 1.1 ("1.1", or anything else) is written as "1.0".
HANIM_VERSIONS: dict[str, str] = {"1.0": "1.0", "2.0": "2.0"}
HANIM_DEFAULT_VERSION = "1.0"
# What X3D 3.3 XML takes in each node field of its H-Anim nodes: the schema's content models
# (narrower than 19775-1's field types: no HAnimSite or HAnimDisplacer in an HAnimJoint, no
# Coordinate in an HAnimSegment) and containerField choices, less what the field's type
# excludes (the schema takes an HAnimJoint anywhere in an HAnimHumanoid, and a ProtoInstance
# in the humanoid's lists of its skeleton's nodes, where ours, a Transform or Group, is not
# of the field's type: tovrmlx3d says so).  CHILD stands for any child node; a field not
# listed takes nothing (metadata aside).  A test holds this to the schema.
CHILD = "X3DChildNode"
HANIM_CONTENT: dict[str, dict[str, frozenset[str]]] = {
    "HAnimHumanoid": {
        "skeleton": frozenset({"HAnimJoint", "HAnimSite", "ProtoInstance"}),
        "joints": frozenset({"HAnimJoint"}),
        "segments": frozenset({"HAnimSegment"}),
        "sites": frozenset({"HAnimSite"}),
        "viewpoints": frozenset({"HAnimSite"}),
        "skin": frozenset({"Group", "Transform", "Shape", "IndexedFaceSet", "ProtoInstance"}),
        "skinCoord": frozenset({"Coordinate", "CoordinateDouble", "ProtoInstance"}),
        "skinNormal": frozenset({"Normal", "ProtoInstance"}),
    },
    "HAnimJoint": {
        "children": frozenset({"HAnimJoint", "HAnimSegment", "ProtoInstance"}),
        "displacers": frozenset({"ProtoInstance"}),
    },
    "HAnimSegment": {
        "children": frozenset({CHILD, "ProtoInstance"}),
        "coord": frozenset({"ProtoInstance"}),
        "displacers": frozenset({"HAnimDisplacer"}),
    },
    "HAnimSite": {"children": frozenset({CHILD, "ProtoInstance"})},
    "HAnimDisplacer": {},
}
# The fields whose nodes the schema wants after all other content (an HAnimSegment's
# HAnimDisplacers follow its children, ROUTEs included).
HANIM_LAST: dict[str, tuple[str, ...]] = {"HAnimSegment": ("displacers",)}
# X3D H-Anim nodes that are no child nodes (an X3DGeometricPropertyNode): none but the
# fields HANIM_CONTENT gives take them (no fieldValue either), whatever the 1.1 PROTO's
# body is.
HANIM_PROPERTIES = frozenset({"HAnimDisplacer"})
# The X3D H-Anim nodes' fields of type xs:NMTOKEN, which no space may stand in.
HANIM_TOKENS = frozenset({"name"})
# Reading X3D: its H-Anim nodes back as the 1.1 PROTO nodes, "1.0" as the 1.1 it stands for.
HANIM_NODES_BACK: dict[str, str] = {x3d: vrml for vrml, x3d in HANIM_NODES.items()}
HANIM_FIELD_RENAMES_BACK: dict[tuple[str, str], str] = {
    (node, x3d): vrml for (node, vrml), x3d in HANIM_FIELD_RENAMES.items()
}
HANIM_EVENT_RENAMES_BACK = _event_names(HANIM_FIELD_RENAMES_BACK)
HANIM_VERSIONS_BACK: dict[str, str] = {"1.0": "1.1"}

# The field types X3D added to VRML97's (19775-1 clause 5), read and written like VRML97's of
# the same kind; the scene model keeps their values untyped.
_X3D_ONLY = [
    ("SFDouble", "float", 1),
    ("SFColorRGBA", "float", 4),
    ("SFVec2d", "float", 2),
    ("SFVec3d", "float", 3),
    ("SFVec4d", "float", 4),
    ("SFVec4f", "float", 4),
    ("SFMatrix3d", "float", 9),
    ("SFMatrix3f", "float", 9),
    ("SFMatrix4d", "float", 16),
    ("SFMatrix4f", "float", 16),
]
X3D_FIELD_TYPES: dict[str, FieldType] = {
    **FIELD_TYPES,
    **{name: FieldType(name, kind, width, False) for name, kind, width in _X3D_ONLY},
    **{
        "MF" + name[2:]: FieldType("MF" + name[2:], kind, width, True)
        for name, kind, width in _X3D_ONLY
    },
    "MFBool": FieldType("MFBool", "bool", 0, True),
}
# Every field type name X3D 3.3 has (the schema's fieldTypeChoices): the ones above, and
# MFImage, which the scene model keeps untyped as it does any type VRML97 lacks.
X3D_TYPE_NAMES = frozenset(X3D_FIELD_TYPES) | {"MFImage"}
