"""What X3D round-trip tests compare: a scene less what the writer reported dropping or
clamping, with the VRML97 defaults X3D changed made explicit, and a form that ignores what X3D cannot keep (field order; how untyped values were
written)."""

from __future__ import annotations

from copy import deepcopy
from typing import Any

import numpy as np

from vrmltools.model.scene import Node, ProtoDeclaration, Route, Scene, Untyped, walk_statements
from vrmltools.syntax.reader import read_value
from vrmltools.writers.vrml97 import Writer
from vrmltools.x3d.tables import CHANGED_DEFAULTS, EVENT_RENAMES_BACK, FIELD_RENAMES_BACK
from vrmltools.x3d.writer import X3dWriter


def as_written(scene: Scene, writer: X3dWriter) -> Scene:
    """A copy of the scene without what the writer dropped (at the places it dropped it, and
    the ROUTEs it dropped), with the values it clamped."""
    memo: dict[int, Any] = {}
    copy = deepcopy(scene, memo)
    for owner, field, node in writer.dropped:
        mine, gone = memo[id(owner)], memo[id(node)]
        if isinstance(mine, list):  # a statement list
            mine[:] = [s for s in mine if s is not gone]
            continue
        value = mine.fields.get(field)
        if isinstance(value, Untyped):
            value.items = [i for i in value.items if i is not gone]
        elif isinstance(value, list):
            mine.fields[field] = [n for n in value if n is not gone]
        elif value is gone:
            mine.fields[field] = None
    for node, field, value in writer.clamps:
        memo[id(node)].fields[field] = value
    for node, field in writer.dropped_fields:
        del memo[id(node)].fields[field]
    _vrml97_names(copy)
    _changed_defaults(copy)
    dropped = {id(memo[id(r)]) for r in _dropped_routes(scene, writer)}
    if dropped:
        _remove_routes(copy, dropped)
    return copy


def _changed_defaults(scene: Scene) -> None:
    """A built-in node's fields whose default X3D changed, when it leaves them out (and gets
    them from no IS), set to the VRML97 default: the writer writes them so."""
    for node in scene.walk(protos=True, unique=True):
        mapped = {f for f, _ in node.is_maps}
        if node.spec is None or not node.spec.builtin:
            continue
        for name in CHANGED_DEFAULTS.get(node.type, ()):
            if name not in node.fields and name not in mapped:
                node.fields[name] = node.get(name)


def _vrml97_names(scene: Scene) -> None:
    """X3D names written in a VRML97 file (``Collision { enabled FALSE }``, ROUTE to
    ``set_enabled``) read back under the VRML97 names, typed."""
    for item in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(item, Route):
            for node, attr in (
                (item.source_node, "source_field"),
                (item.target_node, "target_field"),
            ):
                if node is not None:
                    old = getattr(item, attr)
                    setattr(item, attr, EVENT_RENAMES_BACK.get((node.type, old), old))
        if not isinstance(item, Node) or item.spec is None or not item.spec.builtin:
            continue
        item.is_maps = [(EVENT_RENAMES_BACK.get((item.type, f), f), p) for f, p in item.is_maps]
        for name in list(item.fields):
            vrml = FIELD_RENAMES_BACK.get((item.type, name))
            value = item.fields[name]
            if vrml is None or not isinstance(value, Untyped):
                continue
            del item.fields[name]
            ftype = item.spec.fields[vrml].type
            nodes = [i for i in value.items if isinstance(i, Node)]
            if ftype == "MFNode":
                item.fields[vrml] = nodes
            else:
                item.fields[vrml] = read_value(Writer().untyped(value, ""), ftype)


def _dropped_routes(scene: Scene, writer: X3dWriter) -> list[Route]:
    return [route for element, route in writer.routes if element.getparent() is None]


def _remove_routes(scene: Scene, dropped: set[int]) -> None:
    lists = [scene.statements]
    for item in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(item, Node):
            lists.append(item.statements)
        elif isinstance(item, ProtoDeclaration):
            lists.append(item.body)
    for statements in lists:
        statements[:] = [s for s in statements if id(s) not in dropped]


def comparable(scene: Scene) -> Scene:
    """The scene (changed in place) with fields in name order, NULL and [ ] node fields left
    out, and untyped values as tokens."""
    for node in scene.walk(protos=True, unique=True):
        node.fields = {k: _tokens(v) for k, v in sorted(node.fields.items()) if not _empty(v)}
    for item in walk_statements(scene.statements, protos=True, unique=True):
        decls = item.interface if isinstance(item, (Node, ProtoDeclaration)) else []
        for decl in decls:
            decl.value = None if _empty(_tokens(decl.value)) else _tokens(decl.value)
    return scene


def _empty(value: Any) -> bool:
    """NULL or [ ] for a node field: X3D XML writes no element, as for the default."""
    if isinstance(value, Untyped):
        return not value.items
    return value is None or (isinstance(value, list) and not value)


def _tokens(value: Any) -> Any:
    if not isinstance(value, Untyped):
        return value
    tokens: list[Any] = []
    for item in value.items:
        if isinstance(item, np.ndarray):
            tokens.extend(repr(float(v)) for v in item.ravel().tolist())
        elif isinstance(item, bool):
            tokens.append("true" if item else "false")
        elif isinstance(item, str):
            tokens.extend(_words(item))
        else:
            tokens.append(item)
    return Untyped(tokens, False)


def _words(text: str) -> list[str]:
    words = text.replace('"', " ").replace(",", " ").split()
    out = []
    for word in words:
        try:
            out.append(repr(float(word)))
        except ValueError:
            out.append(word.lower() if word in ("TRUE", "FALSE") else word)
    return out
