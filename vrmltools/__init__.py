"""vrmltools: VRML97 / X3D worlds and H-Anim humanoids — read, check, convert, stream.

The library API::

    scene = vrmltools.load("world.wrl")      # or vrmltools.parse(text)
    scene.defs["Body"]["translation"]         # field values (numpy arrays for MF numbers)
    text = vrmltools.dump(scene)              # canonical VRML97
    scene.write("out.wrl")                    # atomic
"""

from vrmltools.errors import Diagnostic, Location, VrmlError
from vrmltools.model.scene import (
    ExternProtoDeclaration,
    FieldDecl,
    Image,
    Node,
    ProtoDeclaration,
    Route,
    Scene,
)
from vrmltools.syntax.reader import load, parse, read, read_value
from vrmltools.writers.vrml97 import dump

__version__ = "0.1.0"

__all__ = [
    "Diagnostic",
    "ExternProtoDeclaration",
    "FieldDecl",
    "Image",
    "Location",
    "Node",
    "ProtoDeclaration",
    "Route",
    "Scene",
    "VrmlError",
    "dump",
    "load",
    "parse",
    "read",
    "read_value",
]
