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
__all__ = sorted(_HOMES)

if TYPE_CHECKING:  # the same names, for type checkers (re-exported: "X as X")
    from vrmltools.errors import Diagnostic as Diagnostic
    from vrmltools.errors import Location as Location
    from vrmltools.errors import VrmlError as VrmlError
    from vrmltools.model.scene import ExternProtoDeclaration as ExternProtoDeclaration
    from vrmltools.model.scene import FieldDecl as FieldDecl
    from vrmltools.model.scene import Image as Image
    from vrmltools.model.scene import Node as Node
    from vrmltools.model.scene import ProtoDeclaration as ProtoDeclaration
    from vrmltools.model.scene import Route as Route
    from vrmltools.model.scene import Scene as Scene
    from vrmltools.syntax.reader import load as load
    from vrmltools.syntax.reader import parse as parse
    from vrmltools.syntax.reader import read as read
    from vrmltools.syntax.reader import read_value as read_value
    from vrmltools.writers.vrml97 import dump as dump


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'vrmltools' has no attribute {name!r}")
    value = getattr(import_module(home), name)
    globals()[name] = value  # once
    return value
