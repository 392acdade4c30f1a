"""The H-Anim 1.1 conformance checker: ``check_humanoids(scene) -> HanimReport``.

For each humanoid (see :mod:`vrmltools.hanim.discovery`) it checks the PROTO interfaces
(:mod:`vrmltools.hanim.interface`; each PROTO once per file) and the tree
(:mod:`vrmltools.hanim.rules`), and summarises the figure: name, declared version, the
H-Anim version its interfaces look like, joints and the Level of Articulation they reach
(facts sheet §3: LOA 0-3, cumulative), segments, sites, viewpoints, and which joints are
animated by which ROUTEs.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import Humanoid, find_humanoids, role_of
from vrmltools.hanim.interface import GENERATIONS, check_interface, generation
from vrmltools.hanim.rules import RULES, humanoid_label, where
from vrmltools.model.scene import Node, Scene
from vrmltools.spec import hanim
from vrmltools.spec.nodes import NodeType

SUPPORTED_VERSIONS = ("1.1",)


@dataclass(eq=False)
class HumanoidReport:
    """What was found about one humanoid, and what is wrong with it."""

    humanoid: Humanoid
    version: str  # the version field
    interface: str  # the H-Anim version its PROTO interfaces look like: 1.1 | 200x | 2.0
    loa: int | None  # Level of Articulation reached; None without HumanoidRoot
    diagnostics: list[Diagnostic] = field(default_factory=list)

    @property
    def name(self) -> str:
        value = self.humanoid.node.get("name", "")
        return value if isinstance(value, str) else ""

    @property
    def conformant(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)

    def labels(self, role: str) -> list[str]:
        return [p.label for p in self.humanoid.of_role(role)]

    @property
    def viewpoints(self) -> list[str]:
        return [_viewpoint_label(n) for n in self.humanoid.listed("viewpoints")]

    @property
    def animated(self) -> dict[str, list[dict[str, str]]]:
        """joint -> the channels driving it (field, sending node and its type)."""
        out: dict[str, list[dict[str, str]]] = {}
        for c in self.humanoid.channels:
            entry = {"field": c.field, "source": c.source, "source_type": c.source_type}
            out.setdefault(c.joint, []).append(entry)
        return out

    def as_dict(self) -> dict[str, Any]:
        node = self.humanoid.node
        return {
            "name": self.name,
            "def": node.name,
            "proto": node.type,
            "in_proto": self.humanoid.proto,
            "location": str(node.location) if node.location else None,
            "version": self.version,
            "interface": self.interface,
            "joints": self.labels("Joint"),
            "loa": self.loa,
            "segments": self.labels("Segment"),
            "sites": self.labels("Site"),
            "displacers": self.labels("Displacer"),
            "viewpoints": self.viewpoints,
            "animated": self.animated,
            "conformant": self.conformant,
            "errors": sum(d.is_error for d in self.diagnostics),
            "warnings": sum(not d.is_error for d in self.diagnostics),
        }


@dataclass(eq=False)
class HanimReport:
    """The findings for one scene: per humanoid, and every diagnostic once."""

    file: str | None
    humanoids: list[HumanoidReport]
    diagnostics: list[Diagnostic]

    @property
    def conformant(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)

    @property
    def codes(self) -> set[str]:
        return {d.code for d in self.diagnostics}

    def as_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "humanoids": [h.as_dict() for h in self.humanoids],
            "diagnostics": [d.as_dict() for d in self.diagnostics],
            "conformant": self.conformant,
        }


def check_humanoids(scene: Scene, version: str = "1.1") -> HanimReport:
    """Find every humanoid in ``scene`` and check it against H-Anim ``version`` (1.1)."""
    if version not in SUPPORTED_VERSIONS:
        raise ValueError(f"H-Anim {version} is not supported; supported: {SUPPORTED_VERSIONS}")
    checked: dict[int, list[Diagnostic]] = {}
    reports = [_check_one(h, checked) for h in find_humanoids(scene)]
    diagnostics: list[Diagnostic] = []
    seen: set[int] = set()
    for report in reports:
        for d in report.diagnostics:
            if id(d) not in seen:
                seen.add(id(d))
                diagnostics.append(d)
    if not reports:
        diagnostics.append(
            Diagnostic(
                "H100",
                "no humanoid found (no PROTO with the Humanoid interface is instanced)",
                None if scene.filename is None else _file_location(scene.filename),
                hint="a Humanoid PROTO has the fields humanoidBody, joints, segments, sites...",
            )
        )
    return HanimReport(scene.filename, reports, diagnostics)


def _check_one(humanoid: Humanoid, checked: dict[int, list[Diagnostic]]) -> HumanoidReport:
    specs = _role_specs(humanoid)
    diagnostics: list[Diagnostic] = []
    for role, spec in specs:
        if id(spec) not in checked:
            checked[id(spec)] = list(check_interface(role, spec))
        diagnostics.extend(checked[id(spec)])
    gen = generation(specs)
    if humanoid.body_field not in ("humanoidBody", None):  # None: H104 says it lacks it
        diagnostics.insert(0, _later_humanoid(humanoid, gen))
    diagnostics.extend(_later_fields_set(humanoid))
    for rule in RULES:
        diagnostics.extend(rule(humanoid))
    names = {p.name for p in humanoid.of_role("Joint")}
    version = humanoid.node.get("version", "")
    return HumanoidReport(
        humanoid,
        version if isinstance(version, str) else "",
        gen,
        hanim.loa_reached(names),
        diagnostics,
    )


def _later_fields_set(humanoid: Humanoid) -> Iterator[Diagnostic]:
    """H107 for a later version's field set on a part whose interface lacks it (X3D input:
    an HAnimJoint's skinCoordIndex is kept as written on the 1.1 Joint), once a field."""
    said: set[tuple[str, str]] = set()
    parts = [(humanoid.node, "Humanoid"), *((p.node, p.role) for p in humanoid.parts)]
    for node, role in parts:
        declared = node.spec.fields if node.spec is not None else {}
        for name in sorted(node.fields.keys() - declared.keys()):
            later = hanim.later_fields()[role].get(name)
            if later is None or later.version not in GENERATIONS or (role, name) in said:
                continue
            said.add((role, name))
            yield Diagnostic(
                "H107",
                f"{role} {node.name or node.type}: {name} is an H-Anim {later.version} field "
                f"({later.note}), set here but not part of 1.1",
                node.location,
                hint="remove it for a 1.1 humanoid, or declare the humanoid's later version",
            )


def _role_specs(humanoid: Humanoid) -> list[tuple[str, NodeType]]:
    out: dict[int, tuple[str, NodeType]] = {}
    for node in [humanoid.node, *(p.node for p in humanoid.parts)]:
        role = role_of(node.spec)
        if role and node.spec is not None:
            out.setdefault(id(node.spec), (role, node.spec))
    return list(out.values())


def _later_humanoid(humanoid: Humanoid, gen: str) -> Diagnostic:
    body = humanoid.body_field
    return Diagnostic(
        "H108",
        f"{humanoid_label(humanoid)} uses the H-Anim {gen if gen != '1.1' else '200x'} "
        f"interface ({body} instead of humanoidBody), not H-Anim 1.1",
        where(humanoid.node),
        hint="declare the H-Anim 1.1 Humanoid PROTO (humanoidBody) to publish it as 1.1",
    )


def _viewpoint_label(node: Node) -> str:
    description = node.get("description", "") if node.type == "Viewpoint" else ""
    return node.name or (description if isinstance(description, str) else "") or node.type


def _file_location(filename: str) -> Any:
    from vrmltools.errors import Location

    return Location(filename)
