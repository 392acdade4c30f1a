"""Shared inputs of the stream tests: the animated corpus and small worlds as text."""

from __future__ import annotations

from corpus import vrml97_files

ANIMATED = [e for e in vrml97_files() if e.category in ("animated", "hanim")]

HEADER = "#VRML V2.0 utf8\n"

# A small world with every interpolator kind the paper's table knows, two cycle lengths and
# a key exactly on a packet boundary (t = 1 s) next to keys between boundaries.
SMALL = (
    HEADER
    + """
DEF Root Transform { children [
  DEF Arm Transform { children Shape { appearance Appearance { material DEF Mat Material { } }
                                      geometry IndexedFaceSet { coord DEF Pts Coordinate {
                                        point [ 0 0 0, 1 0 0, 0 1 0 ] } coordIndex [ 0 1 2 ] } } }
] }
DEF Light DirectionalLight { }
DEF Clock TimeSensor { cycleInterval 2.5 loop TRUE }
DEF Short TimeSensor { cycleInterval 0.75 loop TRUE }
DEF Move PositionInterpolator { key [ 0 0.4 0.7 1 ] keyValue [ 0 0 0, 1 2 3, -1 0 0.5, 0 0 0 ] }
DEF Turn OrientationInterpolator { key [ 0 0.5 1 ] keyValue [ 0 0 1 0, 0 1 0 3, 1 0 0 -2 ] }
DEF Dim ScalarInterpolator { key [ 0 1 ] keyValue [ 0.25 1 ] }
DEF Tint ColorInterpolator { key [ 0 0.5 1 ] keyValue [ 1 0 0, 0 1 0, 0 0 1 ] }
DEF Morph CoordinateInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 0 0, 0 1 0, 0 0 1, 1 0 1, 0 1 1 ] }
ROUTE Clock.fraction_changed TO Move.set_fraction
ROUTE Move.value_changed TO Arm.set_translation
ROUTE Clock.fraction_changed TO Turn.set_fraction
ROUTE Turn.value_changed TO Arm.set_rotation
ROUTE Short.fraction_changed TO Dim.set_fraction
ROUTE Dim.value_changed TO Light.set_intensity
ROUTE Short.fraction_changed TO Tint.set_fraction
ROUTE Tint.value_changed TO Mat.set_diffuseColor
ROUTE Clock.fraction_changed TO Morph.set_fraction
ROUTE Morph.value_changed TO Pts.set_point
"""
)
