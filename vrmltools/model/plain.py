"""A scene as plain nested tuples: what "the same scene" means for round-trip checks.

Locations and resolved interfaces are left out; numbers compare bit for bit (``-0`` and
``0`` differ); a node seen again in its namespace becomes ``("USE", name)``, so sharing is
part of the comparison.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vrmltools.model.scene import (
    ExternProtoDeclaration,
    FieldDecl,
    Image,
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    Statement,
    Untyped,
    Word,
    canonical_header,
)


def to_plain(scene: Scene) -> tuple[Any, ...]:
    seen: set[int] = set()
    return (
        canonical_header(scene.header),
        tuple(scene.comments),
        tuple(scene.meta),
        tuple(_statement(s, seen) for s in scene.statements),
    )


def _statement(statement: Statement, seen: set[int]) -> Any:
    if isinstance(statement, Node):
        return _node(statement, seen)
    if isinstance(statement, Route):
        r = statement
        return ("ROUTE", r.source, r.source_field, r.target, r.target_field)
    if isinstance(statement, ProtoDeclaration):
        body_seen: set[int] = set()
        return (
            "PROTO",
            statement.name,
            tuple(_decl(d, seen) for d in statement.interface),
            tuple(_statement(s, body_seen) for s in statement.body),
        )
    assert isinstance(statement, ExternProtoDeclaration)
    return (
        "EXTERNPROTO",
        statement.name,
        tuple(_decl(d, seen) for d in statement.interface),
        tuple(statement.urls),
    )


def _decl(decl: FieldDecl, seen: set[int]) -> Any:
    return (decl.access, decl.type, decl.name, decl.is_ref, _value(decl.value, seen))


def _node(node: Node, seen: set[int]) -> Any:
    if id(node) in seen:
        return ("USE", node.name)
    if node.name is not None:
        seen.add(id(node))
    return (
        "NODE",
        node.type,
        node.name,
        tuple((name, _value(value, seen)) for name, value in node.fields.items()),
        tuple(node.is_maps),
        tuple(_decl(d, seen) for d in node.interface),
        tuple(_statement(s, seen) for s in node.statements),
    )


def _value(value: Any, seen: set[int]) -> Any:
    if isinstance(value, Node):
        return _node(value, seen)
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, Word):
        return ("word", str(value))
    if isinstance(value, Untyped):
        return ("untyped", value.bracketed, tuple(_value(i, seen) for i in value.items))
    if isinstance(value, Image):
        return ("image", value.width, value.height, value.components, value.pixels.tobytes())
    if isinstance(value, tuple):
        return ("vec", np.asarray(value, dtype=np.float64).tobytes())
    if isinstance(value, float):
        return ("float", np.float64(value).tobytes())
    if isinstance(value, list):
        return ("list", tuple(_value(v, seen) for v in value))
    return value
