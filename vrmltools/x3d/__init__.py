"""X3D: VRML97 scenes to X3D XML and classic encoding, and X3D XML back to scenes.

``tables`` holds what the two directions share as data (node and field tables generated from
the X3D 3.3 schema, VRML97 -> X3D renames, access names, profiles); ``writer`` and ``reader``
are the mirrored pair over those tables.
"""
