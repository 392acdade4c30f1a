"""vrmltools: VRML97 / X3D worlds and H-Anim humanoids — read, check, convert, stream.

The library API::

    scene = vrmltools.load("world.wrl")      # or vrmltools.parse(text)
    scene.defs["Body"]["translation"]         # field values (numpy arrays for MF numbers)
    text = vrmltools.dump(scene)              # canonical VRML97
    scene.write("out.wrl")                    # atomic

The names are imported when first used, so ``import vrmltools.cli`` (the command's entry)
starts without loading the parser first, and a Ctrl-C then can still end it quietly.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_HOMES = {  # name -> the module it comes from
    "Diagnostic": "vrmltools.errors",
    "Location": "vrmltools.errors",
    "VrmlError": "vrmltools.errors",
    "ExternProtoDeclaration": "vrmltools.model.scene",
    "FieldDecl": "vrmltools.model.scene",
    "Image": "vrmltools.model.scene",
    "Node": "vrmltools.model.scene",
    "ProtoDeclaration": "vrmltools.model.scene",
    "Route": "vrmltools.model.scene",
    "Scene": "vrmltools.model.scene",
    "load": "vrmltools.syntax.reader",
    "parse": "vrmltools.syntax.reader",
    "read": "vrmltools.syntax.reader",
    "read_value": "vrmltools.syntax.reader",
    "dump": "vrmltools.writers.vrml97",
}
__all__ = [  # the names of _HOMES (a literal, for the tools that read it)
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

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'vrmltools' has no attribute {name!r}")
    value = getattr(import_module(home), name)
    globals()[name] = value  # once
    return value
