"""The scene model: plain data, no I/O.

Field values, by field type (see :mod:`vrmltools.spec.fieldtypes`):

========================  ===========================================================
SFBool / SFInt32          ``bool`` / ``int``
SFFloat / SFTime          ``float``
SFVec2f ... SFRotation    ``tuple`` of floats
SFString / MFString       ``str`` / ``list[str]``
SFImage                   :class:`Image`
SFNode / MFNode           :class:`Node` or ``None`` / ``list[Node]``
MFInt32                   numpy ``int32`` array, shape ``(n,)`` (``int64`` if out of range)
MFFloat / MFTime          numpy ``float64`` array, shape ``(n,)``
MFVec2f ... MFRotation    numpy ``float64`` array, shape ``(n, width)``
========================  ===========================================================

A ``USE`` is the same :class:`Node` object again, as in VRML (no copy).  Floats are kept as
the doubles the text denotes, so ``0.7`` writes back as ``0.7``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import chain
from typing import Any, Union

import numpy as np

from vrmltools.errors import Diagnostic, Location
from vrmltools.spec.nodes import NodeType


@dataclass(eq=False)
class Image:
    """An SFImage: ``width height components`` and one packed integer per pixel."""

    width: int
    height: int
    components: int
    pixels: np.ndarray  # uint32, shape (width * height,), bottom row first

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Image)
            and (self.width, self.height, self.components)
            == (other.width, other.height, other.components)
            and np.array_equal(self.pixels, other.pixels)
        )


VRML97_HEADER = "#VRML V2.0 utf8"
_HEADER_TAIL = re.compile(r"#VRML[ \t]+V2\.0[ \t]+\S+(?P<tail>.*)")


def canonical_header(header: str | None) -> str:
    """The header a writer emits: ``#VRML V2.0 utf8`` plus the original's trailing text."""
    match = _HEADER_TAIL.match(header or "")
    return VRML97_HEADER + (match.group("tail").rstrip() if match else "")


class Word(str):
    """A bare identifier written where a value goes (extension nodes such as CosmoWorlds')."""


@dataclass(eq=False)
class Untyped:
    """The value of a field whose type is unknown (unknown node, field or field type), kept
    as written: ``items`` are numpy arrays (runs of numbers: int64 when written as integers),
    strings, bools, ``None`` (NULL), :class:`Word` or :class:`Node`; ``bracketed`` tells
    ``[ ... ]`` from a single value."""

    items: list[Any]
    bracketed: bool


@dataclass(eq=False)
class FieldDecl:
    """An interface declaration of a PROTO, EXTERNPROTO or Script."""

    access: str  # eventIn | eventOut | field | exposedField
    type: str
    name: str
    value: Any = None  # the default (PROTO) or initial value (Script field); None for events
    is_ref: str | None = None  # Script declarations inside a PROTO body may be IS-connected
    location: Location | None = None


@dataclass(eq=False)
class Node:
    """A node instance: its type name, the fields given in the file, DEF name and place."""

    type: str
    fields: dict[str, Any] = field(default_factory=dict)  # explicit values, in file order
    name: str | None = None  # DEF name
    is_maps: list[tuple[str, str]] = field(default_factory=list)  # (field or event, item) IS
    interface: list[FieldDecl] = field(default_factory=list)  # Script declarations
    statements: list[Statement] = field(default_factory=list)  # ROUTE/PROTO inside the body
    location: Location | None = None
    spec: NodeType | None = None  # resolved interface (built-in, PROTO or Script's own)

    def __getitem__(self, name: str) -> Any:
        """The field's value: as given in the file, else the interface default."""
        if name in self.fields:
            return self.fields[name]
        if self.spec is not None and name in self.spec.fields:
            from vrmltools.syntax.reader import read_value  # the grammar reads defaults

            return self.spec.default(name, read_value)
        raise KeyError(f"{self.type} has no field {name!r}")

    def get(self, name: str, default: Any = None) -> Any:
        try:
            return self[name]
        except KeyError:
            return default

    def child_nodes(self) -> Iterator[Node]:
        """Nodes held directly in SFNode/MFNode values (fields and Script declarations)."""
        for value in self.fields.values():
            yield from _nodes_in(value)
        for decl in self.interface:
            yield from _nodes_in(decl.value)

    def __repr__(self) -> str:
        where = f" at {self.location}" if self.location else ""
        name = f"DEF {self.name} " if self.name else ""
        return f"<{name}{self.type}{where}>"


def _nodes_in(value: Any) -> Iterator[Node]:
    if isinstance(value, Untyped):
        value = value.items
    if isinstance(value, Node):
        yield value
    elif isinstance(value, list):
        for item in value:
            if isinstance(item, Node):
                yield item


@dataclass(eq=False)
class ProtoDeclaration:
    """``PROTO Name [ interface ] { body }``; the body is its own DEF namespace."""

    name: str
    interface: list[FieldDecl]
    body: list[Statement]
    location: Location | None = None
    defs: dict[str, Node] = field(default_factory=dict)

    @property
    def root(self) -> Node | None:
        """The first node of the body: it fixes the node type of the prototype."""
        return next((s for s in self.body if isinstance(s, Node)), None)


@dataclass(eq=False)
class ExternProtoDeclaration:
    """``EXTERNPROTO Name [ interface ] urls``; ``resolved`` is filled on request."""

    name: str
    interface: list[FieldDecl]
    urls: list[str]
    location: Location | None = None
    resolved: ProtoDeclaration | None = None


@dataclass(eq=False)
class Route:
    """``ROUTE source.source_field TO target.target_field``, with the nodes it names."""

    source: str
    source_field: str
    target: str
    target_field: str
    location: Location | None = None  # at its source node's name
    source_node: Node | None = None
    target_node: Node | None = None
    target_location: Location | None = None  # at its destination node's name

    def __repr__(self) -> str:
        return f"<ROUTE {self.source}.{self.source_field} TO {self.target}.{self.target_field}>"


Statement = Union[Node, ProtoDeclaration, ExternProtoDeclaration, Route]  # noqa: UP007 (3.10)


@dataclass(eq=False)
class Scene:
    """A parsed world: top-level statements in order, plus the header and leading comments."""

    statements: list[Statement] = field(default_factory=list)
    header: str | None = "#VRML V2.0 utf8"
    comments: list[str] = field(default_factory=list)  # leading comment lines, without '#'
    filename: str | None = None
    defs: dict[str, Node] = field(default_factory=dict)  # top-level DEF namespace, last wins
    diagnostics: list[Diagnostic] = field(default_factory=list)
    meta: list[tuple[str, str]] = field(default_factory=list)  # X3D META statements, if any
    inlines: dict[str, Scene] = field(default_factory=dict)  # Inline url -> scene, on request

    @property
    def nodes(self) -> list[Node]:
        """Top-level nodes."""
        return [s for s in self.statements if isinstance(s, Node)]

    @property
    def routes(self) -> list[Route]:
        """Top-level ROUTEs (and those written inside top-level node bodies)."""
        return [s for s in walk_statements(self.statements, protos=False) if isinstance(s, Route)]

    @property
    def protos(self) -> list[ProtoDeclaration | ExternProtoDeclaration]:
        return [
            s for s in self.statements if isinstance(s, (ProtoDeclaration, ExternProtoDeclaration))
        ]

    def __iter__(self) -> Iterator[Node]:
        """Every node occurrence of the scene graph (not PROTO bodies), depth first."""
        return walk_nodes(self.statements, protos=False)

    def walk(self, *, protos: bool = False, unique: bool = False) -> Iterator[Node]:
        """Nodes depth first; ``protos`` adds PROTO bodies and defaults, ``unique`` visits each
        node once (a USE is not entered again)."""
        return walk_nodes(self.statements, protos=protos, unique=unique)

    def write(self, path: str, **options: Any) -> None:
        from vrmltools.io import write_text
        from vrmltools.writers.vrml97 import iter_dump

        write_text(path, iter_dump(self, **options))


def walk_statements(
    statements: list[Statement], *, protos: bool, unique: bool = False
) -> Iterator[Statement]:
    """Statements depth first: nodes, ROUTEs and PROTOs, including those in node bodies.

    With ``unique`` each node is yielded and entered once; otherwise every occurrence is
    (a USE'd subtree again), with a guard against cycles made through Script fields.
    An explicit stack, not recursion: a chain of USEs or PROTOs thousands deep costs no
    Python frames, and each statement costs the same at any depth.
    """
    seen: set[int] | None = set() if unique else None
    path: set[int] = set()  # the nodes being entered: meeting one again is a cycle
    stack: list[tuple[Iterator[Statement], int | None]] = [(iter(statements), None)]
    while stack:
        items, owner = stack[-1]
        statement = next(items, None)
        if statement is None:
            stack.pop()
            if owner is not None:
                path.discard(owner)
            continue
        if isinstance(statement, Node):
            key = id(statement)
            if key in path or (seen is not None and key in seen):
                continue
            if seen is not None:
                seen.add(key)
            yield statement
            path.add(key)
            stack.append((chain(statement.child_nodes(), statement.statements), key))
            continue
        yield statement
        if protos and isinstance(statement, ProtoDeclaration):
            defaults = (node for decl in statement.interface for node in _nodes_in(decl.value))
            stack.append((chain(defaults, statement.body), None))


def walk_nodes(
    statements: list[Statement], *, protos: bool, unique: bool = False
) -> Iterator[Node]:
    for statement in walk_statements(statements, protos=protos, unique=unique):
        if isinstance(statement, Node):
            yield statement
