"""From raw statements to the typed scene: node types, field types, DEF/USE, IS, ROUTEs.

One pass in document order, with VRML's scopes (ISO/IEC 14772-1 4.6.2, 4.8.3): the file is
one DEF namespace and each PROTO definition is its own; PROTO names are visible in the
declaring scope and the scopes nested in it.  Problems become located diagnostics; what can
still be understood is kept, so one run reports every problem of a file.
"""

from __future__ import annotations

import re
from collections import ChainMap
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vrmltools.errors import Diagnostic, Location
from vrmltools.model.scene import (
    ExternProtoDeclaration,
    FieldDecl,
    Node,
    ProtoDeclaration,
    Route,
    Statement,
    Untyped,
    Word,
    walk_statements,
)
from vrmltools.spec.fieldtypes import FIELD_TYPES, FieldType
from vrmltools.spec.nodes import BUILTIN_NODES, FieldSpec, NodeType, node_type_from_items
from vrmltools.syntax.rules import bottom_up, check_rules
from vrmltools.syntax.transform import (
    Meta,
    Numbers,
    OddString,
    RawField,
    RawIs,
    RawList,
    RawNode,
    RawPlace,
    UseRef,
    char_column,
)
from vrmltools.syntax.transform import Word as RawWord
from vrmltools.syntax.values import ValueTypeError, ints_of, mixed_numbers, read_typed

RESERVED = frozenset(
    [
        "DEF",
        "EXTERNPROTO",
        "FALSE",
        "IS",
        "NULL",
        "PROTO",
        "ROUTE",
        "TO",
        "TRUE",
        "USE",
        "eventIn",
        "eventOut",
        "exposedField",
        "field",
    ]
)

# Which body items an interface item of each access type may be IS-connected to (4.8.3).
IS_ALLOWED = {
    "exposedField": {"exposedField"},
    "field": {"field", "exposedField"},
    "eventIn": {"eventIn", "exposedField"},
    "eventOut": {"eventOut", "exposedField"},
}

_BAD = object()  # a value that could not be typed (already reported)

# Nodes and PROTO bodies nested deeper than this (together) are refused: the typed tree is
# built and written recursively, and real worlds stay far below it (H-Anim humanoids reach
# about 30 levels, PROTOs in PROTOs two or three).
MAX_DEPTH = 100
CHILD_FIELDS = frozenset({"children", "level", "choice"})  # fields whose nodes are children


Known = dict[int, frozenset[str]]  # id of a PROTO's NodeType -> its child_interfaces


def child_interfaces(spec: NodeType, known: Known) -> frozenset[str]:
    """The fields of a PROTO that its body maps (``IS``) to a field holding children,
    directly or through another PROTO: a node given in one is a child of the instance.
    Worked out once per PROTO into ``known`` (a humanoid has hundreds of Joints), the
    PROTOs a body goes through first (no recursion: a chain of them may be thousands long)."""
    found = known.get(id(spec))
    if found is not None:
        return found
    for each in bottom_up(spec, _inner_protos, known):
        declaration = each.declaration
        if not isinstance(declaration, ProtoDeclaration):
            continue  # an EXTERNPROTO's body is elsewhere
        out: set[str] = set()
        for node in walk_statements(declaration.body, protos=False, unique=True):
            if isinstance(node, Node) and node.is_maps:
                inner = node.spec
                nested = known.get(id(inner), frozenset()) if inner else frozenset()
                out |= {i for body_field, i in node.is_maps if body_field in CHILD_FIELDS | nested}
        known[id(each)] = frozenset(out)
    return known.get(id(spec), frozenset())


def _inner_protos(spec: NodeType) -> Iterator[NodeType]:
    """The PROTO types of the nodes with IS in ``spec``'s PROTO body."""
    declaration = spec.declaration
    if isinstance(declaration, ProtoDeclaration):
        for node in walk_statements(declaration.body, protos=False, unique=True):
            if isinstance(node, Node) and node.is_maps and node.spec and not node.spec.builtin:
                yield node.spec


def implied_clash(
    decl: FieldDecl, decls: Iterable[FieldDecl], owner: str, access: str = "exposedField"
) -> tuple[FieldDecl, str] | None:
    """The declaration of ``decls`` named as an event that ``decl``, an exposedField, implies
    (``x`` has ``set_x`` and ``x_changed``, ISO/IEC 14772-1 4.7: a ROUTE to one could mean
    either), with V505's message (``access``: the access type's name as the input has it)."""
    if decl.access != "exposedField":
        return None
    implied = {f"set_{decl.name}", f"{decl.name}_changed"}
    clash = next((d for d in decls if d.name in implied), None)
    if clash is None:
        return None
    return clash, f"{owner} declares {clash.name}, which {access} {decl.name} implies"


@dataclass
class Scope:
    """A DEF namespace with the PROTO types visible in it."""

    protos: ChainMap[str, NodeType]
    proto: ProtoDeclaration | None = None  # the PROTO whose body this is (for IS)
    defs: dict[str, Node] = field(default_factory=dict)
    open_nodes: set[int] = field(default_factory=set)  # nodes being built: USE of one is a cycle
    pending_routes: list[Route] = field(default_factory=list)
    # > 0 while typing fields of a Script or PROTO instance: a USE of an enclosing node there
    # is no cycle of the transformation hierarchy (a Script may hold itself in a field).
    indirect: int = 0
    outer: Scope | None = None  # for a PROTO default's namespace: the declaring scope
    route_keys: set[tuple[int, str, int, str]] = field(default_factory=set)  # node ids

    def node_type(self, name: str) -> NodeType | None:
        return self.protos.get(name) or BUILTIN_NODES.get(name)


def line_starts(data: bytes, chunk: int = 1 << 20) -> np.ndarray:
    """Byte offsets of every line's start: 8 bytes a line (a list of ints takes ~36)."""
    ends = [
        np.flatnonzero(np.frombuffer(data, np.uint8, min(chunk, len(data) - at), at) == 10) + at
        for at in range(0, len(data), chunk)
    ]
    return np.concatenate([np.zeros(1, np.int64), *(e + 1 for e in ends)])


class Resolver:
    """Types one file's raw statements; collects diagnostics instead of stopping."""

    def __init__(self, filename: str | None, data: bytes) -> None:
        self.filename = filename
        self.data = data  # UTF-8; the parser's columns count bytes
        self.ascii = data.isascii()
        self.diagnostics: list[Diagnostic] = []
        self.meta: list[tuple[str, str]] = []
        self.depth = 0  # nodes and PROTO bodies open (MAX_DEPTH)
        self.proto_depth = 0  # PROTO bodies open
        self.known: Known = {}  # child_interfaces of each PROTO met
        self._line_starts: np.ndarray | None = None

    # diagnostics ---------------------------------------------------------------------------
    def loc(self, location: Location | None) -> Location:
        """A place in this file, in characters (the parser's are in bytes)."""
        if location is None:
            return Location(self.filename)
        if not isinstance(location, RawPlace):
            return location  # made here already
        column = location.column
        if not self.ascii and column > 1:
            if location.offset is not None:  # the line's head, found back from the offset
                start = self.data.rfind(b"\n", 0, location.offset) + 1
                column = char_column(self.data[start : location.offset], column)
            elif (line := self.line_bytes(location.line)) is not None:
                column = char_column(line, column)
        return Location(self.filename, location.line, column)

    def line_bytes(self, line: int) -> bytes | None:
        if line <= 0:
            return None
        if self._line_starts is None:
            self._line_starts = line_starts(self.data)
        if line > len(self._line_starts):
            return None
        start = int(self._line_starts[line - 1])
        end = self.data.find(b"\n", start)
        return self.data[start : end if end >= 0 else len(self.data)]

    def source_line(self, line: int) -> str | None:
        found = self.line_bytes(line)
        return None if found is None else found.decode("utf-8", "replace")

    def report(
        self, code: str, message: str, location: Location | None, hint: str | None = None
    ) -> None:
        loc = self.loc(location)
        self.diagnostics.append(
            Diagnostic(code, message, loc, "", self.source_line(loc.line), hint)
        )

    # statements ----------------------------------------------------------------------------
    def scope_statements(self, raws: list[Any], scope: Scope) -> list[Statement]:
        """The statements of one namespace (the file or a PROTO body)."""
        statements: list[Statement] = []
        for raw in raws:
            if isinstance(raw, Meta):
                self.report("V114", f"META {raw.name!r} is X3D, not VRML97; kept", raw.location)
                self.meta.append((raw.name, raw.content))
                continue
            statement = self.statement(raw, scope)
            if statement is not None:
                statements.append(statement)
        self.finish_routes(scope)
        return statements

    def statement(self, raw: Any, scope: Scope) -> Statement | None:
        if isinstance(raw, (RawNode, UseRef)):
            return self.node(raw, scope)
        if isinstance(raw, ProtoDeclaration):
            return self.proto(raw, scope)
        if isinstance(raw, ExternProtoDeclaration):
            return self.externproto(raw, scope)
        if isinstance(raw, Route):
            return self.route(raw, scope)
        raise TypeError(f"unexpected statement {raw!r}")  # pragma: no cover - grammar bug

    # nodes ---------------------------------------------------------------------------------
    def node(self, raw: RawNode | UseRef, scope: Scope) -> Node | None:
        if isinstance(raw, UseRef):
            return self.use(raw, scope)
        if self.depth >= MAX_DEPTH:
            self.too_deep("", raw.location)
            return None
        self.depth += 1
        try:
            return self.new_node(raw, scope)
        finally:
            self.depth -= 1

    def too_deep(self, what: str, location: Location | None) -> None:
        levels = "nodes and PROTO bodies" if self.proto_depth else "nodes"
        self.report("V204", f"{what}{levels} nested deeper than {MAX_DEPTH} levels", location)

    def new_node(self, raw: RawNode, scope: Scope) -> Node:
        node = Node(raw.type, name=raw.name, location=self.loc(raw.location))
        if raw.name is not None:
            self.define(node, raw, scope)
        scope.open_nodes.add(id(node))
        spec = scope.node_type(raw.type)
        if spec is None:
            self.unknown_node(node, raw, scope)
        else:
            if raw.type == "Script" and spec.builtin:
                spec = self.script_type(raw, spec)
            node.spec = spec
            instance = not spec.builtin and raw.type != "Script"
            children = child_interfaces(spec, self.known) if instance else frozenset()
            for element in raw.elements:
                # a PROTO instance's field may hold any node, itself too (a Script's
                # reference), unless its body makes what the field holds children
                held = instance and not (isinstance(element, RawField) and element.name in children)
                scope.indirect += held
                self.element(node, element, spec, scope)
                scope.indirect -= held
        scope.open_nodes.discard(id(node))
        return node

    def use(self, raw: UseRef, scope: Scope) -> Node | None:
        node = scope.defs.get(raw.name)
        outer = scope.outer
        while node is None and outer is not None:
            node = outer.defs.get(raw.name)
            if node is not None:
                self.report(
                    "V410",
                    f"USE {raw.name} in a PROTO default names a node DEFined outside it",
                    raw.location,
                    "each PROTO default value is its own DEF namespace; some browsers allow this",
                )
                return node
            outer = outer.outer
        if node is None:
            self.report("V400", f"USE {raw.name}: no node is DEFined with that name", raw.location)
            return None
        if id(node) in scope.open_nodes and not scope.indirect:
            self.report(
                "V401", f"USE {raw.name} inside the node it names makes a cycle", raw.location
            )
            return None
        return node

    def check_name(self, name: str, owner: str, location: Location | None) -> None:
        """An interface item's name may not be a keyword (Annex A: an Id is no keyword)."""
        if name in RESERVED:
            self.report("V314", f"{owner}: the name {name!r} is a reserved word", location)

    def define(self, node: Node, raw: RawNode, scope: Scope) -> None:
        assert raw.name is not None
        if raw.name in RESERVED:
            self.report("V314", f"DEF name {raw.name!r} is a reserved word", raw.location)
        if raw.name in scope.defs:
            self.report("V406", f"DEF {raw.name} again: later USEs mean the new node", raw.location)
        scope.defs[raw.name] = node

    def unknown_node(self, node: Node, raw: RawNode, scope: Scope) -> None:
        """Keep a node of unknown type as written: its values untyped, its nodes resolved."""
        names = list(BUILTIN_NODES) + list(scope.protos)
        close = close_matches(raw.type, names)
        hint = f"did you mean {close[0]}?" if close else "declare it with PROTO or EXTERNPROTO"
        at = self.loc(raw.type_location) if raw.type_location is not None else raw.location
        self.report("V301", f"unknown node type {raw.type}; kept as written", at, hint)
        for element in raw.elements:
            if isinstance(element, RawField):
                node.fields[element.name] = self.untyped(element.value, scope)
            elif isinstance(element, RawIs):
                node.is_maps.append((element.name, element.interface_name))
            elif isinstance(element, FieldDecl):
                self.salvage(element.value, scope)
            else:
                statement = self.statement(element, scope)
                if statement is not None:
                    node.statements.append(statement)

    def untyped(self, raw: Any, scope: Scope) -> Untyped:
        if isinstance(raw, RawList):
            return Untyped(
                [i for i in (self.untyped_item(r, scope) for r in raw) if i is not _BAD], True
            )
        item = self.untyped_item(raw, scope)
        return Untyped([] if item is _BAD else [item], False)

    def untyped_item(self, raw: Any, scope: Scope) -> Any:
        if isinstance(raw, Numbers):
            if raw.error is not None:  # a value kept as written must still be numbers
                self.report("V303", f"a value kept as written: {raw.error}", error_place(raw))
                return _BAD
            if not (raw.integral or raw.values is None):
                return raw.values
            try:
                return ints_of(raw)
            except ValueTypeError as error:  # hex beside a fraction, or past 64 bits
                kept = mixed_numbers(raw) if raw.text is not None else raw.values
                if kept is None:
                    self.report("V303", f"a value kept as written: {error}", error_place(raw))
                    return _BAD
                return kept
        if isinstance(raw, (RawNode, UseRef)):
            node = self.node(raw, scope)
            return _BAD if node is None else node
        if isinstance(raw, RawWord):
            return Word(raw.text)
        return raw  # str, bool, None

    def salvage(self, raw: Any, scope: Scope) -> None:
        if isinstance(raw, (RawNode, UseRef)):
            self.node(raw, scope)
        elif isinstance(raw, RawList):
            for item in raw:
                self.salvage(item, scope)

    def script_type(self, raw: RawNode, spec: NodeType) -> NodeType:
        """A Script's interface: the built-in fields plus its own declarations."""
        items = dict(spec.fields)
        declared: dict[str, FieldDecl] = {}
        for element in raw.elements:
            if not isinstance(element, FieldDecl):
                continue
            self.check_name(element.name, "Script", element.location)
            known, first = items.get(element.name), declared.get(element.name)
            if known is None:
                items[element.name] = FieldSpec(element.access, element.type, element.name)
                declared[element.name] = element
            elif (
                (known.access, known.type) != (element.access, element.type)
                or known in spec.fields.values()
                # a repeated identical declaration is the idiom for several IS on one item
                # (Titania adds the value in one more); two without any IS are a mistake
                or first is None
                or (first.is_ref is None and element.is_ref is None)
            ):
                self.report("V505", f"Script declares {element.name} twice", element.location)
        for decl in declared.values():  # an exposedField in a Script is X3D's (V308)
            clash = implied_clash(decl, declared.values(), "Script")
            if clash is not None:
                self.report("V505", clash[1], clash[0].location)
        return node_type_from_items("Script", items.values(), builtin=False)

    def element(self, node: Node, element: Any, spec: NodeType, scope: Scope) -> None:
        if isinstance(element, RawField):
            self.field(node, element, spec, scope)
        elif isinstance(element, RawIs):
            self.is_field(node, element, spec, scope)
        elif isinstance(element, FieldDecl):
            self.script_decl(node, element, scope)
        else:
            statement = self.statement(element, scope)
            if statement is not None:
                node.statements.append(statement)

    def field(self, node: Node, raw: RawField, spec: NodeType, scope: Scope) -> None:
        item = spec.field(raw.name)
        if item is None:
            if self.bad_field(node, raw.name, spec, raw.location):
                node.fields[raw.name] = self.untyped(raw.value, scope)
            else:
                self.salvage(raw.value, scope)
            return
        if item.type not in FIELD_TYPES:  # the PROTO's declaration was reported (V309)
            node.fields[raw.name] = self.untyped(raw.value, scope)
            return
        if raw.name in node.fields:
            self.report(
                "V306",
                f"{node.type}.{raw.name} is given twice; the last value is kept",
                raw.location,
            )
            node.fields.pop(raw.name, None)  # the later value goes last, as in the file
        value = self.value(raw.value, item.type, scope, raw.location, f"{node.type}.{raw.name}")
        if value is not _BAD:
            node.fields[raw.name] = value

    def bad_field(self, node: Node, name: str, spec: NodeType, location: Location) -> bool:
        """Report a name that is not a field; True when it is unknown (kept as written)."""
        if spec.event_in(name) or spec.event_out(name):
            self.report(
                "V304", f"{node.type}.{name} is an event; it cannot be given a value", location
            )
            return False
        close = close_matches(name, list(spec.fields))
        hint = f"did you mean {close[0]}?" if close else None
        self.report("V302", f"{node.type} has no field {name}; kept as written", location, hint)
        return True

    def is_field(self, node: Node, raw: RawIs, spec: NodeType, scope: Scope) -> None:
        body_access = self.body_access(spec, raw.name)
        if body_access is None:
            self.bad_field(node, raw.name, spec, raw.location)
            return
        item = spec.any_item(raw.name)
        assert item is not None
        if self.check_is(raw.interface_name, item.type, body_access, scope, raw.location):
            node.is_maps.append((raw.name, raw.interface_name))  # (kept when only warned of)

    @staticmethod
    def body_access(spec: NodeType, name: str) -> str | None:
        item = spec.fields.get(name)
        if item is not None:
            return item.access
        if spec.event_in(name) is not None:
            return "eventIn"  # set_x of an exposedField
        if spec.event_out(name) is not None:
            return "eventOut"  # x_changed of an exposedField
        return None

    def check_is(
        self, interface_name: str, body_type: str, body_access: str, scope: Scope, loc: Location
    ) -> bool:
        """Report what is wrong with an IS; whether it is kept: when nothing is, or only
        its access (V503, a warning: written as it was, for the browser to judge)."""
        found = is_finding(scope.proto, interface_name, body_type, body_access)
        if found is not None:
            self.report(*found, loc)
        return found is None or found[0] == "V503"

    def script_decl(self, node: Node, decl: FieldDecl, scope: Scope) -> None:
        decl.location = self.loc(decl.location)
        if node.type != "Script" or node.spec is None or node.spec.builtin:
            self.report(
                "V307",
                f"{decl.access} {decl.name}: interface declarations belong in a Script",
                decl.location,
            )
            self.salvage(decl.value, scope)
            return
        if decl.access == "exposedField":
            self.report(
                "V308", f"exposedField {decl.name} in a Script is X3D, not VRML97", decl.location
            )
        if decl.type not in FIELD_TYPES:
            self.report("V309", f"unknown field type {decl.type}; kept as written", decl.location)
            if decl.value is not None:
                decl.value = self.untyped(decl.value, scope)
        elif decl.is_ref is not None:
            self.check_is(decl.is_ref, decl.type, decl.access, scope, decl.location)
        elif decl.access in ("field", "exposedField"):
            scope.indirect += 1
            value = self.value(decl.value, decl.type, scope, decl.location, f"Script.{decl.name}")
            scope.indirect -= 1
            decl.value = None if value is _BAD else value
        node.interface.append(decl)

    # values --------------------------------------------------------------------------------
    def value(self, raw: Any, type_name: str, scope: Scope, loc: Location, what: str) -> Any:
        ftype = FIELD_TYPES[type_name]
        if ftype.kind == "node":
            return self.node_value(raw, ftype, scope, loc, what)
        if isinstance(raw, RawWord):
            return self.word_value(raw, ftype, what)
        try:
            value = read_typed(raw, ftype)
        except ValueTypeError as error:
            where = error_place(raw) or loc
            self.report("V303", f"{what} ({type_name}): {error}", where)
            return _BAD
        if ftype.kind == "string":
            return self.plain_strings(value, what)
        self.check_numbers(value, ftype, raw, loc, what)
        return value

    def plain_strings(self, value: str | list[str], what: str) -> str | list[str]:
        """``value`` as plain ``str``, each :class:`OddString` reported (V205) but inline
        script code, where a backslash is the script language's (``'\\n'``)."""
        for item in [value] if isinstance(value, str) else value:
            if isinstance(item, OddString) and not _INLINE_SCRIPT.match(item):
                self.report(
                    "V205",
                    f'{what}: "{item.escape}" is no escape in VRML97 (only \\" and \\\\); '
                    "kept as written",
                    item.place,
                )
        return str(value) if isinstance(value, str) else [str(v) for v in value]

    def word_value(self, raw: RawWord, ftype: FieldType, what: str) -> Any:
        if ftype.name == "SFBool" and raw.text.lower() in ("true", "false"):
            self.report("V310", f"{what}: write {raw.text.upper()}, not {raw.text}", raw.location)
            return raw.text.lower() == "true"
        self.report("V316", f"{what} ({ftype.name}): {raw.text!r} is not a value", raw.location)
        return _BAD

    def check_numbers(
        self, value: Any, ftype: FieldType, raw: Any, loc: Location, what: str
    ) -> None:
        if ftype.kind == "float" and isinstance(raw, (Numbers, RawList)):
            finite = (
                np.isfinite(value).all() if ftype.multi or ftype.width > 1 else np.isfinite(value)
            )
            if not finite:
                self.report("V313", f"{what}: a number is too large for a double", loc)
        elif ftype.kind == "int" and ftype.multi and value.dtype == np.int64:
            self.report("V312", f"{what}: a number is outside the 32-bit range", loc)

    def node_value(self, raw: Any, ftype: FieldType, scope: Scope, loc: Location, what: str) -> Any:
        if not ftype.multi:
            if raw is None:
                return None
            if isinstance(raw, (RawNode, UseRef)):
                node = self.node(raw, scope)
                return _BAD if node is None else node
            self.report("V303", f"{what} (SFNode): expected a node or NULL", loc)
            self.salvage(raw, scope)
            return _BAD
        if isinstance(raw, (RawNode, UseRef)):
            node = self.node(raw, scope)
            return [] if node is None else [node]
        if raw is None:
            self.report("V315", f"{what}: NULL is not an MFNode value; read as [ ]", loc)
            return []
        if not isinstance(raw, RawList):
            self.report("V303", f"{what} (MFNode): expected nodes", loc)
            return _BAD
        nodes: list[Node] = []
        nulls = iter(raw.nulls)
        for item in raw:
            if item is None:
                at = next(nulls, loc)
                self.report("V315", f"{what}: NULL in an MFNode list is dropped", at)
            elif isinstance(item, (RawNode, UseRef)):
                node = self.node(item, scope)
                if node is not None:
                    nodes.append(node)
            else:
                self.report("V303", f"{what} (MFNode): expected nodes", loc)
        return nodes

    # PROTO and EXTERNPROTO -----------------------------------------------------------------
    def interface(
        self, decls: list[FieldDecl], scope: Scope, owner: str, *, values: bool
    ) -> list[FieldDecl]:
        seen: set[str] = set()
        out: list[FieldDecl] = []
        # Each default is its own DEF namespace; the other defaults and the declaring scope
        # are looked at after it, with a warning (browsers differ here).
        shared = Scope(scope.protos, scope.proto, outer=scope)
        for decl in decls:
            decl.location = self.loc(decl.location)
            if decl.type not in FIELD_TYPES:
                self.report("V309", f"{owner}: unknown field type {decl.type}", decl.location)
                if decl.value is not None:
                    decl.value = self.untyped(decl.value, scope)
                out.append(decl)
                continue
            self.check_name(decl.name, owner, decl.location)
            if decl.name in seen:
                self.report("V505", f"{owner} declares {decl.name} twice", decl.location)
                continue
            seen.add(decl.name)
            clash = implied_clash(decl, decls, owner)
            if clash is not None:
                self.report("V505", clash[1], clash[0].location)
            if decl.is_ref is not None:
                self.report("V500", f"{owner}: IS is not allowed in an interface", decl.location)
                decl.is_ref = None
            if values and decl.access in ("field", "exposedField"):
                own = Scope(scope.protos, scope.proto, outer=shared)
                value = self.value(
                    decl.value, decl.type, own, decl.location, f"{owner}.{decl.name}"
                )
                decl.value = None if value is _BAD else value
                shared.defs.update(own.defs)
            out.append(decl)
        return out

    def proto(self, raw: ProtoDeclaration, scope: Scope) -> ProtoDeclaration | None:
        raw.location = self.loc(raw.location)
        if self.depth >= MAX_DEPTH:  # a PROTO body is a level of nesting, as a node is
            self.too_deep(f"PROTO {raw.name}: ", raw.location)
            return None
        body_scope = Scope(scope.protos.new_child(), raw)
        self.depth += 1
        self.proto_depth += 1
        try:
            raw.interface = self.interface(raw.interface, scope, f"PROTO {raw.name}", values=True)
            raw.body = self.scope_statements(raw.body, body_scope)
        finally:
            self.depth -= 1
            self.proto_depth -= 1
        raw.defs = body_scope.defs
        if raw.root is None:
            self.report("V504", f"PROTO {raw.name} has no node in its body", raw.location)
        self.declare(raw.name, raw, scope)
        return raw

    def externproto(self, raw: ExternProtoDeclaration, scope: Scope) -> ExternProtoDeclaration:
        raw.location = self.loc(raw.location)
        raw.interface = self.interface(
            raw.interface, scope, f"EXTERNPROTO {raw.name}", values=False
        )
        urls = self.value(raw.urls, "MFString", scope, raw.location, f"EXTERNPROTO {raw.name} url")
        raw.urls = [] if urls is _BAD else urls
        self.declare(raw.name, raw, scope)
        return raw

    def declare(
        self, name: str, decl: ProtoDeclaration | ExternProtoDeclaration, scope: Scope
    ) -> None:
        if name in BUILTIN_NODES:
            self.report("V511", f"PROTO {name} shadows the built-in node {name}", decl.location)
        elif name in scope.protos.maps[0]:
            self.report(
                "V506", f"PROTO {name} is declared again; the later one is used", decl.location
            )
        items = [FieldSpec(d.access, d.type, d.name, None, d.value) for d in decl.interface]
        scope.protos[name] = node_type_from_items(name, items, declaration=decl)

    # ROUTEs --------------------------------------------------------------------------------
    def route(self, route: Route, scope: Scope) -> Route:
        route.location = self.loc(route.location)
        route.target_location = self.loc(route.target_location)
        source, target = scope.defs.get(route.source), scope.defs.get(route.target)
        if source is None or target is None:
            scope.pending_routes.append(route)
        else:
            self.connect(route, source, target, scope)
        return route

    def finish_routes(self, scope: Scope) -> None:
        """ROUTEs that named a node not yet DEFined: the end of the scope decides."""
        for route in scope.pending_routes:
            missing = [n for n in (route.source, route.target) if n not in scope.defs]
            if missing:
                where = route.location if missing[0] == route.source else route.target_location
                self.report("V402", f"ROUTE names {missing[0]}, which is not DEFined", where)
                continue
            self.report("V409", "ROUTE comes before the DEF of a node it names", route.location)
            self.connect(route, scope.defs[route.source], scope.defs[route.target], scope)
        scope.pending_routes = []

    def connect(self, route: Route, source: Node, target: Node, scope: Scope) -> None:
        route.source_node, route.target_node = source, target
        # by the nodes, not their names: a name DEFined again names another node
        key = (id(source), route.source_field, id(target), route.target_field)
        if key in scope.route_keys:
            self.report("V408", "this ROUTE is given twice", route.location)
        scope.route_keys.add(key)
        for code, message, where, hint in route_findings(route):
            self.report(code, message, where, hint)


def is_finding(
    proto: ProtoDeclaration | None, interface_name: str, body_type: str, body_access: str
) -> tuple[str, str] | None:
    """What is wrong (code, message) with ``IS interface_name`` on a body item of
    ``body_type`` and ``body_access`` in ``proto``'s body, or None."""
    if proto is None:
        return "V500", f"IS {interface_name} outside a PROTO body"
    item = next((d for d in proto.interface if d.name == interface_name), None)
    if item is None:
        return "V501", f"PROTO {proto.name} has no interface item {interface_name}"
    if item.type != body_type:
        return "V502", f"IS {interface_name} connects {body_type} to {item.type}"
    if body_access not in IS_ALLOWED[item.access]:
        return (
            "V503",
            f"IS {interface_name}: a PROTO {item.access} cannot connect to a {body_access}; "
            "kept as written",
        )
    return None


Finding = tuple[str, str, "Location | None", "str | None"]  # code, message, where, hint


def route_findings(route: Route) -> Iterator[Finding]:
    """What is wrong with a ROUTE between its two nodes (``source_node``/``target_node``):
    an eventOut or eventIn their types lack (V403/V404, with the nearest name as a hint),
    or events of two types (V405).  Nodes of an unknown type are reported already."""
    source, target = route.source_node, route.target_node
    if source is None or target is None or source.spec is None or target.spec is None:
        return
    out = source.spec.event_out(route.source_field)
    if out is None:
        yield (
            "V403",
            f"{route.source} ({source.type}) has no eventOut {route.source_field}",
            route.location,
            _event_hint(source.spec, route.source_field, out=True),
        )
    inn = target.spec.event_in(route.target_field)
    if inn is None:
        yield (
            "V404",
            f"{route.target} ({target.type}) has no eventIn {route.target_field}",
            route.target_location or route.location,
            _event_hint(target.spec, route.target_field, out=False),
        )
    if out is not None and inn is not None and out.type != inn.type:
        yield (
            "V405",
            f"ROUTE connects {out.type} {route.source_field} to {inn.type} {route.target_field}",
            route.location,
            None,
        )


def _event_hint(spec: NodeType, name: str, *, out: bool) -> str | None:
    names = [
        n
        for n, f in spec.fields.items()
        if f.access in (("eventOut", "exposedField") if out else ("eventIn", "exposedField"))
    ]
    close = close_matches(name, names)
    return f"did you mean {close[0]}?" if close else None


def close_matches(name: str, names: list[str]) -> list[str]:
    """The closest of ``names`` to a misspelt one, for a hint (difflib is loaded only for a
    file that has a problem: a clean read never needs it)."""
    import difflib

    return difflib.get_close_matches(name, names, n=1)


_INLINE_SCRIPT = re.compile(r"\s*(?:java|ecma|vrml)script:", re.IGNORECASE)


def error_place(raw: Any) -> Location | None:
    """Where in a raw value a typing error is: the bad run of numbers, or the value itself."""
    runs = (
        [raw]
        if isinstance(raw, Numbers)
        else [r for r in raw if isinstance(r, Numbers)]
        if isinstance(raw, RawList)
        else []
    )
    bad = next((r for r in runs if r.error is not None), None)
    if bad is None and isinstance(raw, RawList):  # a word among the numbers: point at it
        word = next((r for r in raw if isinstance(r, RawWord)), None)
        if word is not None:
            return word.location
    bad = bad or (runs[0] if runs else None)
    return None if bad is None else RawPlace(None, bad.line, bad.column)


def resolve_scene(
    raws: list[Any], filename: str | None, data: bytes
) -> tuple[list[Statement], dict[str, Node], list[tuple[str, str]], list[Diagnostic]]:
    """Type one file's raw statements: statements, top-level DEFs, META and diagnostics."""
    resolver = Resolver(filename, data)
    scope = Scope(ChainMap())
    statements = resolver.scope_statements(raws, scope)
    check_rules(statements, resolver.report)
    return statements, scope.defs, resolver.meta, resolver.diagnostics


def resolve_value(raw: Any, type_name: str) -> Any:
    """Type a single raw value with no DEF context (defaults, the API)."""
    resolver = Resolver(None, b"")
    value = resolver.value(raw, type_name, Scope(ChainMap()), Location(None), type_name)
    if resolver.diagnostics and any(d.is_error for d in resolver.diagnostics):
        from vrmltools.errors import VrmlSemanticError

        raise VrmlSemanticError(diagnostics=resolver.diagnostics)
    return value


__all__ = ["Resolver", "Scope", "resolve_scene", "resolve_value"]
