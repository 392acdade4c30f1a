"""Finding humanoids in a scene by interface, whatever their PROTOs are called.

A node type plays an H-Anim role when its interface looks like that role's (H-Anim 1.1
§1 and the later versions of facts sheet §6): a Humanoid has ``joints`` and a body
(``humanoidBody``, or the 200x ``skeleton``); a Joint has ``children`` and joint limits
or skinning fields; a Segment has ``children`` and mass properties; a Displacer has
``coordIndex`` and ``displacements``; a Site is a named Transform-like interface made of
Site items only.  A PROTO called ``Joint`` or ``Segment`` (or ``HAnimJoint``...) whose
interface has none of the marks is still that, not a Site: the marks are optional items;
one called ``Site`` with items of its own is still a Site; and one called ``Humanoid``,
``Joint`` or ``Segment`` that lacks a required item is still that part when it has one
of its items (``_NAMED_NEEDS``), so the checker can say what it lacks (H104).
Field names are looked at, never types, so a PROTO whose field types are wrong is still
found (and then reported).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from vrmltools.model.scene import (
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    Statement,
    walk_nodes,
    walk_statements,
)
from vrmltools.spec import hanim
from vrmltools.spec.nodes import NodeType

BODY_FIELDS = ("humanoidBody", "skeleton")  # 1.1, then 200x and later
LIST_FIELDS = ("joints", "segments", "sites", "viewpoints")
_JOINT_MARKS = frozenset({"llimit", "ulimit", "limitOrientation", "stiffness", "skinCoordIndex"})
_SEGMENT_MARKS = frozenset({"centerOfMass", "momentsOfInertia", "mass"})
_SITE_ITEMS = frozenset(hanim.interfaces()["Site"])


def role_of(spec: NodeType | None) -> str | None:
    """The H-Anim role a node type's interface plays, or None."""
    if spec is None or spec.builtin or spec.name == "Script":
        return None
    names = set(spec.fields)
    if "joints" in names and names & set(BODY_FIELDS):
        return "Humanoid"
    if {"coordIndex", "displacements"} <= names:
        return "Displacer"
    if "children" in names and names & _JOINT_MARKS:
        return "Joint"
    if "children" in names and names & _SEGMENT_MARKS:
        return "Segment"
    # A Joint or Segment without its optional items looks like a Site, and a Site with an
    # item of its own like nothing: the PROTO's name decides.
    named = _NAMED_ROLES.get(spec.name.removeprefix("HAnim"))
    if named is not None and names & _NAMED_NEEDS[named]:
        return named  # what it lacks of its interface is H104
    if "name" in names and names <= _SITE_ITEMS and names & {"children", "translation"}:
        return "Site"
    return None


_NAMED_ROLES = {"Humanoid": "Humanoid", "Joint": "Joint", "Segment": "Segment", "Site": "Site"}
# the items a PROTO of one of those names needs to be taken for that part
_NAMED_NEEDS = {
    "Humanoid": frozenset({*BODY_FIELDS, "joints", "name", "version"}),
    "Joint": frozenset({"children", "name"}),
    "Segment": frozenset({"children", "name"}),
    "Site": frozenset({"children", "translation"}),
}


@dataclass(eq=False)
class Part:
    """A Joint, Segment, Site or Displacer found in a humanoid's tree."""

    node: Node
    role: str
    parent: Part | None  # the nearest enclosing part
    via: str  # the field of the enclosing node that holds it ("children", "displacers"...)
    holder: Node | None = None  # the node that holds it when that is no part (a Transform)

    @property
    def name(self) -> str:
        value = self.node.get("name", "")
        return value if isinstance(value, str) else ""

    @property
    def label(self) -> str:
        """How messages name it: its name, else its DEF name, else its type."""
        return self.name or (f"DEF {self.node.name}" if self.node.name else self.node.type)

    @property
    def parent_joint(self) -> Part | None:
        above = self.parent
        while above is not None and above.role != "Joint":
            above = above.parent
        return above


@dataclass(frozen=True)
class Channel:
    """One ROUTE that drives a joint: ``source.source_field -> joint.field``."""

    joint: str
    field: str  # the Joint field the event sets (rotation, translation...)
    source: str  # DEF name of the sending node
    source_type: str  # OrientationInterpolator, Script...
    route: Route


@dataclass(eq=False)
class Humanoid:
    """One humanoid: its node, the parts in its tree (document order) and the ROUTEs in."""

    node: Node
    parts: list[Part] = field(default_factory=list)
    repeated: list[Part] = field(default_factory=list)  # a part met again in the tree (USE)
    top: list[Node] = field(default_factory=list)  # the nodes of its body field
    channels: list[Channel] = field(default_factory=list)
    proto: str | None = None  # the PROTO whose body holds it, if one does

    @property
    def label(self) -> str:
        """How messages name it: ``humanoid 'nancy'``, else by DEF name or PROTO."""
        name = self.node.get("name", "")
        inside = f" in PROTO {self.proto}" if self.proto is not None else ""
        if name and isinstance(name, str):
            return f"humanoid {name!r}{inside}"
        return f"humanoid {self.node.name or self.node.type}{inside}"

    @property
    def body_field(self) -> str | None:
        spec = self.node.spec
        return next((f for f in BODY_FIELDS if spec and f in spec.fields), None)

    def of_role(self, role: str) -> list[Part]:
        return [p for p in self.parts if p.role == role]

    def listed(self, list_field: str) -> list[Node]:
        value = self.node.get(list_field, [])
        return [v for v in value if isinstance(v, Node)] if isinstance(value, list) else []


def find_humanoids(scene: Scene) -> list[Humanoid]:
    """Every humanoid of the scene graph, then every one in a PROTO body (a wrapper such as
    ``PROTO Avatar [ ] { Humanoid { ... } }``: checked once, as written there), each with
    its parts and the animation ROUTEs of its own scope."""
    found = []
    for statements, proto in _scopes(scene):
        routes = [s for s in walk_statements(statements, protos=False) if isinstance(s, Route)]
        for node in walk_nodes(statements, protos=False, unique=True):
            if role_of(node.spec) == "Humanoid":
                humanoid = collect_humanoid(node)
                humanoid.proto = proto
                humanoid.channels = list(_channels(humanoid, routes))
                found.append(humanoid)
    return found


def _scopes(scene: Scene) -> Iterator[tuple[list[Statement], str | None]]:
    """The file's statements, then each PROTO body's (nested ones too), with its name."""
    yield scene.statements, None
    for statement in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(statement, ProtoDeclaration):
            yield statement.body, statement.name


def collect_humanoid(node: Node) -> Humanoid:
    """One Humanoid node's parts (joints, segments, sites, displacers, in tree order), without
    matching ROUTEs to them (what :func:`find_humanoids` adds; callers that only need the
    tree skip that cost)."""
    humanoid = Humanoid(node)
    body = humanoid.body_field
    top = node.get(body, []) if body else []
    humanoid.top = [n for n in top if isinstance(n, Node)] if isinstance(top, list) else []
    seen: set[int] = set()
    for child in humanoid.top:
        _visit(child, None, body or "", humanoid, seen, None)
    return humanoid


def _visit(
    node: Node,
    parent: Part | None,
    via: str,
    humanoid: Humanoid,
    seen: set[int],
    holder: Node | None,
) -> None:
    role = role_of(node.spec)
    part = Part(node, role, parent, via, holder) if role and role != "Humanoid" else None
    if id(node) in seen:
        if part is not None:
            humanoid.repeated.append(part)
        return
    seen.add(id(node))
    if part is not None:
        humanoid.parts.append(part)
    for name, value in node.fields.items():
        for child in _nodes(value):
            holder = None if part is not None else node
            _visit(child, part or parent, name if part else via, humanoid, seen, holder)


def _nodes(value: Any) -> Iterator[Node]:
    if isinstance(value, Node):
        yield value
    elif isinstance(value, list):
        yield from (v for v in value if isinstance(v, Node))


def _channels(humanoid: Humanoid, routes: list[Route]) -> Iterator[Channel]:
    joints = {id(p.node): p for p in humanoid.of_role("Joint")}
    for route in routes:
        part = joints.get(id(route.target_node))
        if part is None or route.source_node is None:
            continue
        target = route.target_field.removeprefix("set_")
        yield Channel(part.label, target, route.source, route.source_node.type, route)
