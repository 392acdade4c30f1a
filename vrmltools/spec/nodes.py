"""Node interfaces: the 54 VRML97 nodes as data, and the same shape for PROTO interfaces.

The built-in table is ``vrml97_nodes.tsv`` (a copy of ``../shared/spec/vrml97-nodes.tsv``:
node, access, type, name, default).  A PROTO or EXTERNPROTO declaration produces a
:class:`NodeType` of the same kind, so built-in and user nodes resolve through one lookup.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.resources import files
from typing import Any

# Reads a default's text for a field type; installed by the reader (it owns the grammar).
DefaultReader = Callable[[str, str], Any]


@dataclass(frozen=True)
class FieldSpec:
    """One interface item: ``exposedField SFVec3f translation 0 0 0``."""

    access: str  # eventIn | eventOut | field | exposedField
    type: str  # a key of FIELD_TYPES
    name: str
    default_text: str | None = None  # as written in the table (built-ins)
    default_value: Any = None  # typed value (PROTO interfaces), or None

    @property
    def is_event(self) -> bool:
        return self.access in ("eventIn", "eventOut")


@dataclass(eq=False)
class NodeType:
    """The interface of a node type, built-in or declared."""

    name: str
    fields: dict[str, FieldSpec]
    builtin: bool = True
    declaration: Any = None  # the ProtoDeclaration / ExternProtoDeclaration, for user types
    _defaults: dict[str, Any] = field(default_factory=dict, repr=False)

    def field(self, name: str) -> FieldSpec | None:
        """A field or exposedField that can be given a value in a node body."""
        spec = self.fields.get(name)
        return spec if spec is not None and not spec.is_event else None

    def event_in(self, name: str) -> FieldSpec | None:
        """An eventIn by its name, or an exposedField by ``name`` or ``set_name``."""
        spec = self.fields.get(name)
        if spec is not None and spec.access in ("eventIn", "exposedField"):
            return spec
        if name.startswith("set_"):
            spec = self.fields.get(name[4:])
            if spec is not None and spec.access == "exposedField":
                return spec
        return None

    def event_out(self, name: str) -> FieldSpec | None:
        """An eventOut by its name, or an exposedField by ``name`` or ``name_changed``."""
        spec = self.fields.get(name)
        if spec is not None and spec.access in ("eventOut", "exposedField"):
            return spec
        if name.endswith("_changed"):
            spec = self.fields.get(name[:-8])
            if spec is not None and spec.access == "exposedField":
                return spec
        return None

    def any_item(self, name: str) -> FieldSpec | None:
        """Any interface item by a name usable in IS (field, event or exposedField alias)."""
        return self.fields.get(name) or self.event_in(name) or self.event_out(name)

    def default(self, name: str, reader: DefaultReader) -> Any:
        """The typed default of a field (read once from the table text, then kept)."""
        if name not in self._defaults:
            spec = self.fields[name]
            if spec.default_text is not None:
                self._defaults[name] = reader(spec.default_text, spec.type)
            else:
                self._defaults[name] = spec.default_value
        return self._defaults[name]


def node_type_from_items(
    name: str, items: Iterable[FieldSpec], *, builtin: bool = False, declaration: Any = None
) -> NodeType:
    return NodeType(name, {i.name: i for i in items}, builtin, declaration)


def _load_builtin() -> dict[str, NodeType]:
    text = files("vrmltools.spec").joinpath("vrml97_nodes.tsv").read_text("utf-8")
    rows: dict[str, list[FieldSpec]] = {}
    for row in csv.DictReader(text.splitlines(), delimiter="\t", quoting=csv.QUOTE_NONE):
        default = row["default"] if row["field_kind"] in ("field", "exposedField") else None
        rows.setdefault(row["node"], []).append(
            FieldSpec(row["field_kind"], row["field_type"], row["field_name"], default)
        )
    return {n: node_type_from_items(n, items, builtin=True) for n, items in rows.items()}


BUILTIN_NODES: dict[str, NodeType] = _load_builtin()

INTERPOLATORS = tuple(n for n in BUILTIN_NODES if n.endswith("Interpolator"))
