"""Which nodes may go where (ISO/IEC 14772-1 clause 6, the "children" and property nodes).

``CLASSES`` names the node types of each class; ``FIELD_CLASS`` gives, for a built-in node's
SFNode/MFNode field, the class its value must belong to.  Fields not listed take any node
(Script fields, PROTO fields whose use is not known).
"""

from __future__ import annotations

CLASSES: dict[str, frozenset[str]] = {
    "child": frozenset(
        [
            "Anchor",
            "Background",
            "Billboard",
            "Collision",
            "ColorInterpolator",
            "CoordinateInterpolator",
            "CylinderSensor",
            "DirectionalLight",
            "Fog",
            "Group",
            "Inline",
            "LOD",
            "NavigationInfo",
            "NormalInterpolator",
            "OrientationInterpolator",
            "PlaneSensor",
            "PointLight",
            "PositionInterpolator",
            "ProximitySensor",
            "ScalarInterpolator",
            "Script",
            "Shape",
            "Sound",
            "SphereSensor",
            "SpotLight",
            "Switch",
            "TimeSensor",
            "TouchSensor",
            "Transform",
            "Viewpoint",
            "VisibilitySensor",
            "WorldInfo",
        ]
    ),
    "geometry": frozenset(
        [
            "Box",
            "Cone",
            "Cylinder",
            "ElevationGrid",
            "Extrusion",
            "IndexedFaceSet",
            "IndexedLineSet",
            "PointSet",
            "Sphere",
            "Text",
        ]
    ),
    "appearance": frozenset({"Appearance"}),
    "material": frozenset({"Material"}),
    "texture": frozenset({"ImageTexture", "MovieTexture", "PixelTexture"}),
    "textureTransform": frozenset({"TextureTransform"}),
    "fontStyle": frozenset({"FontStyle"}),
    "coord": frozenset({"Coordinate"}),
    "color": frozenset({"Color"}),
    "normal": frozenset({"Normal"}),
    "texCoord": frozenset({"TextureCoordinate"}),
    "source": frozenset({"AudioClip", "MovieTexture"}),
}

_CHILDREN = ("Anchor", "Billboard", "Collision", "Group", "Transform")

FIELD_CLASS: dict[tuple[str, str], str] = {
    **{(group, "children"): "child" for group in _CHILDREN},
    **{(group, "addChildren"): "child" for group in _CHILDREN},
    **{(group, "removeChildren"): "child" for group in _CHILDREN},
    ("Collision", "proxy"): "child",
    ("Switch", "choice"): "child",
    ("LOD", "level"): "child",
    ("Shape", "geometry"): "geometry",
    ("Shape", "appearance"): "appearance",
    ("Appearance", "material"): "material",
    ("Appearance", "texture"): "texture",
    ("Appearance", "textureTransform"): "textureTransform",
    ("Text", "fontStyle"): "fontStyle",
    ("Sound", "source"): "source",
    **{
        (geometry, prop): prop
        for geometry in ("IndexedFaceSet", "IndexedLineSet", "PointSet", "ElevationGrid")
        for prop in ("coord", "color", "normal", "texCoord")
        if not (prop in ("normal", "texCoord") and geometry in ("IndexedLineSet", "PointSet"))
        and not (prop == "coord" and geometry == "ElevationGrid")
    },
}
