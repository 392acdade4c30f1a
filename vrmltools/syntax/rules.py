"""Rules over the typed scene that types alone do not catch: where each node may go,
whether values are in their field's range, and whether geometry indices and interpolator
keys agree with the data they index.

All are warnings: browsers go on (they skip the node or the face), and so do we.
"""

from __future__ import annotations

from collections.abc import Callable, Container, Iterable, Iterator
from typing import Any, TypeVar

import numpy as np

from vrmltools.errors import Location
from vrmltools.model.scene import (
    ExternProtoDeclaration,
    Node,
    ProtoDeclaration,
    Statement,
    walk_statements,
)
from vrmltools.spec.nodeclasses import CLASSES, FIELD_CLASS
from vrmltools.spec.ranges import node_ranges

Report = Callable[[str, str, "Location | None"], None]

INDEX_FIELDS = {  # index field -> (property node field, its array field, per-vertex flag)
    "colorIndex": ("color", "color", "colorPerVertex"),
    "normalIndex": ("normal", "vector", "normalPerVertex"),
    "texCoordIndex": ("texCoord", "point", None),
}


def effective_type(
    node: Node, externs: bool = False, known: dict[int, str | None] | None = None
) -> str | None:
    """The built-in type a node acts as: its own, or its PROTO's first body node's (with
    ``externs``, a resolved EXTERNPROTO's too), followed down a chain of PROTOs of any
    length.  ``known`` (id of a declaration -> its type) saves walking a chain again."""
    met: set[int] = set()  # the declarations met, each acting as what the chain ends in
    found: str | None = None
    current: Node | None = node
    while current is not None and current.spec is not None:
        if current.spec.builtin or current.type == "Script":
            found = current.type
            break
        decl = _declaration(current, externs)
        if decl is None or id(decl) in met:  # unresolved, or a cycle of resolved files
            break
        if known is not None and id(decl) in known:
            found = known[id(decl)]
            break
        met.add(id(decl))
        current = decl.root
    if known is not None:
        known.update(dict.fromkeys(met, found))
    return found


def _declaration(node: Node, externs: bool) -> ProtoDeclaration | None:
    decl = node.spec.declaration if node.spec is not None else None
    if externs and isinstance(decl, ExternProtoDeclaration):
        return decl.resolved
    return decl if isinstance(decl, ProtoDeclaration) else None


T = TypeVar("T")


def bottom_up(first: T, inner: Callable[[T], Iterable[T]], known: Container[int]) -> list[T]:
    """``first`` and what it depends on through ``inner``, transitively, each after what
    it depends on; items whose id is in ``known`` and their dependencies are left out, and a
    cycle is cut where it closes.  An explicit stack: a chain thousands long costs no
    Python frames."""
    order: list[T] = []
    met = {id(first)}
    stack = [(first, iter(inner(first)))]
    while stack:
        item, pending = stack[-1]
        following = next(pending, None)
        if following is None:
            stack.pop()
            order.append(item)
        elif id(following) not in met and id(following) not in known:
            met.add(id(following))
            stack.append((following, iter(inner(following))))
    return order


class RuleChecker:
    """``externs``: follow resolved EXTERNPROTOs to the PROTOs they load."""

    def __init__(self, report: Report, externs: bool = False) -> None:
        self.report = report
        self.externs = externs
        self.proto_slots: dict[int, dict[str, str]] = {}  # id of a PROTO -> proto_classes
        self.acts_as: dict[int, str | None] = {}  # id of a PROTO -> its effective_type

    def run(self, statements: list[Statement], classes_only: bool = False) -> None:
        for statement in statements:
            if isinstance(statement, Node):
                self.check_class(statement, "child", "the top level")
        for item in walk_statements(statements, protos=True, unique=True):
            if isinstance(item, Node):
                self.check_fields(item, classes_only)
                if not classes_only:
                    self.check_geometry(item)
                    self.check_interpolator(item)

    # where nodes go ------------------------------------------------------------------------
    def check_class(self, node: Node, cls: str, where: str) -> None:
        actual = effective_type(node, self.externs, self.acts_as)
        if actual is not None and actual not in CLASSES[cls]:
            self.report(
                "V305",
                f"{node.type} cannot be used in {where} (a {cls} node goes there)",
                node.location,
            )

    def slot_class(self, node: Node, name: str) -> str | None:
        if node.spec is None:
            return None
        if node.spec.builtin:
            return FIELD_CLASS.get((node.type, name))
        decl = _declaration(node, self.externs)
        return None if decl is None else self.proto_classes(decl).get(name)

    def proto_classes(self, decl: ProtoDeclaration) -> dict[str, str]:
        """The class each SFNode/MFNode interface item must have, from the body's IS.

        The PROTOs a body's IS go through are worked out first, innermost first, so a
        chain of PROTOs each instancing the one before costs no recursion."""
        found = self.proto_slots.get(id(decl))
        if found is not None:
            return found
        order = bottom_up(decl, self.is_declarations, self.proto_slots)
        for each in order:  # a cycle (of resolved files) sees the part worked out so far
            self.proto_slots[id(each)] = {}
        for each in order:
            slots = self.proto_slots[id(each)]
            for item in walk_statements(each.body, protos=False, unique=True):
                if isinstance(item, Node):
                    for field, interface_name in item.is_maps:
                        cls = self.slot_class(item, field)
                        if cls is not None:
                            slots.setdefault(interface_name, cls)
        return self.proto_slots[id(decl)]

    def is_declarations(self, decl: ProtoDeclaration) -> Iterator[ProtoDeclaration]:
        """The PROTOs of the nodes in ``decl``'s body that have IS."""
        for item in walk_statements(decl.body, protos=False, unique=True):
            if isinstance(item, Node) and item.is_maps and not _builtin(item):
                inner = _declaration(item, self.externs)
                if inner is not None:
                    yield inner

    def check_fields(self, node: Node, classes_only: bool = False) -> None:
        if _builtin(node) and not classes_only:
            self.check_ranges(node)
        for name, value in node.fields.items():
            cls = self.slot_class(node, name)
            if cls is None:
                continue
            for child in _nodes(value):
                self.check_class(child, cls, f"{node.type}.{name}")

    def check_ranges(self, node: Node) -> None:
        """Values outside the range 14772-1 gives their field (browsers clamp them)."""
        for name, bounds in node_ranges(node.type).items():
            value = node.fields.get(name)
            if value is None or isinstance(value, (str, bool)) or _mapped(node, name):
                continue
            outside = bounds.outside(value)
            if outside:
                self.report(
                    "V606",
                    f"{node.type}.{name}: {_count(outside)} outside {bounds}",
                    node.location,
                )

    # geometry ------------------------------------------------------------------------------
    def check_geometry(self, node: Node) -> None:
        if node.type == "ElevationGrid" and _builtin(node):
            self.check_grid(node)
        if node.type not in ("IndexedFaceSet", "IndexedLineSet", "PointSet") or not _builtin(node):
            return
        points = _array(node.get("coord"), "Coordinate", "point")
        if node.type == "PointSet":
            colors = _array(node.get("color"), "Color", "color")
            if points is not None and colors is not None and len(colors) < len(points):
                self.report(
                    "V604",
                    f"PointSet has {len(points)} points but {len(colors)} colors",
                    node.location,
                )
            return
        coord_index = None if _mapped(node, "coordIndex") else node.get("coordIndex")
        if points is not None and coord_index is not None:
            self.check_range(node, "coordIndex", coord_index, len(points), "points")
        for field, (prop, array, per_vertex_flag) in INDEX_FIELDS.items():
            if field not in node.spec.fields:  # type: ignore[union-attr]
                continue
            data = _array(node.get(prop), None, array)
            if data is None or _mapped(node, field, prop):
                continue
            index = node.get(field)
            per_vertex = True if per_vertex_flag is None else node.get(per_vertex_flag)
            if len(index) and per_vertex:
                self.check_matches(node, field, index, coord_index)
            used = index if len(index) else (coord_index if per_vertex else None)
            if used is not None:
                self.check_range(
                    node, field if len(index) else "coordIndex", used, len(data), f"{prop} values"
                )

    def check_grid(self, node: Node) -> None:
        """An ElevationGrid holds xDimension x zDimension heights (ISO/IEC 14772-1, 6.17)."""
        if _mapped(node, "height", "xDimension", "zDimension"):
            return
        height, x, z = node.get("height"), node.get("xDimension"), node.get("zDimension")
        if isinstance(height, np.ndarray) and len(height) != x * z:
            self.report(
                "V604",
                f"ElevationGrid has {len(height)} heights, but xDimension {x} x zDimension "
                f"{z} needs {x * z}",
                node.location,
            )

    def check_range(self, node: Node, field: str, index: np.ndarray, count: int, what: str) -> None:
        if not len(index):
            return
        top, low = int(index.max()), int(index.min())
        if top >= count:
            self.report(
                "V604",
                f"{node.type}.{field} uses index {top}, but there are only {count} {what}",
                node.location,
            )
        elif low < -1:
            self.report(
                "V604", f"{node.type}.{field} holds {low}; only -1 may be negative", node.location
            )

    def check_matches(self, node: Node, field: str, index: np.ndarray, coord_index: Any) -> None:
        if coord_index is None or not len(coord_index):
            return
        n = len(coord_index)
        if len(index) < n or not np.array_equal(index[:n] == -1, coord_index == -1):
            self.report(
                "V604",
                f"{node.type}.{field} does not follow coordIndex "
                "(one entry per vertex, -1 between faces)",
                node.location,
            )

    # interpolators ---------------------------------------------------------------------------
    def check_interpolator(self, node: Node) -> None:
        if not node.type.endswith("Interpolator") or not _builtin(node):
            return
        if _mapped(node, "key", "keyValue"):  # the PROTO instance's values decide
            return
        key, values = node.get("key"), node.get("keyValue")
        if not isinstance(key, np.ndarray) or not isinstance(values, np.ndarray):
            return
        if len(key) and np.any(np.diff(key) < 0):
            self.report("V602", f"{node.type}.key is not non-decreasing", node.location)
        if not len(key):
            return
        if len(values) % len(key) or (
            node.type not in ("CoordinateInterpolator", "NormalInterpolator")
            and len(values) != len(key)
        ):
            self.report(
                "V605",
                f"{node.type} has {len(key)} keys but {len(values)} keyValues",
                node.location,
            )


def _count(outside: list[float]) -> str:
    if len(outside) == 1:
        return f"{outside[0]:g} is"
    return f"{len(outside)} values (first {outside[0]:g}) are"


def _builtin(node: Node) -> bool:
    return node.spec is not None and node.spec.builtin


def _mapped(node: Node, *fields: str) -> bool:
    """Whether any of ``fields`` is IS-connected: in a PROTO body its value is the
    instance's, not the one written there (ISO/IEC 14772-1, 4.8.3)."""
    return any(field in fields for field, _ in node.is_maps)


def _array(holder: Any, type_name: str | None, field: str) -> np.ndarray | None:
    if not isinstance(holder, Node) or not _builtin(holder) or _mapped(holder, field):
        return None
    if type_name is not None and holder.type != type_name:
        return None
    value = holder.get(field)
    return value if isinstance(value, np.ndarray) else None


def _nodes(value: Any) -> Iterator[Node]:
    if isinstance(value, Node):
        yield value
    elif isinstance(value, list):
        yield from (v for v in value if isinstance(v, Node))


def check_rules(statements: list[Statement], report: Report) -> None:
    RuleChecker(report).run(statements)


def check_extern_classes(statements: list[Statement], report: Report) -> None:
    """V305 as only resolved EXTERNPROTOs tell (``--resolve``): an instance whose loaded
    PROTO is the wrong class for its place, or a node in an instance's field the loaded
    body puts where that class does not go; what the file alone gave is not repeated."""
    Finding = tuple[str, str, "Location | None"]

    def collect(into: list[Finding]) -> Report:
        return lambda code, message, location: into.append((code, message, location))

    plain: list[Finding] = []
    loaded: list[Finding] = []
    RuleChecker(collect(plain)).run(statements, classes_only=True)
    RuleChecker(collect(loaded), externs=True).run(statements, classes_only=True)
    for finding in loaded:
        if finding not in plain:
            report(*finding)
