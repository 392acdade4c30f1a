"""Summaries of a scene: what ``vrmltools info`` prints."""

from __future__ import annotations

from collections import Counter
from typing import Any

from vrmltools.model.scene import (
    ExternProtoDeclaration,
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    walk_statements,
)


def scene_info(scene: Scene) -> dict[str, Any]:
    """Counts over the whole file, PROTO bodies included; a USE is not a new node."""
    statements = list(walk_statements(scene.statements, protos=True, unique=True))
    nodes = [s for s in statements if isinstance(s, Node)]
    # every place a node is written (as itself or as USE), minus the nodes themselves
    places = sum(len(list(n.child_nodes())) for n in nodes) + sum(
        isinstance(s, Node) for s in scene.statements
    )
    places += sum(
        isinstance(b, Node) for s in statements if isinstance(s, ProtoDeclaration) for b in s.body
    )
    places += sum(len(list(_decl_nodes(s))) for s in statements if isinstance(s, ProtoDeclaration))
    uses = places - len(nodes)
    types = Counter(n.type for n in nodes)
    return {
        "file": scene.filename,
        "header": scene.header,
        "nodes": len(nodes),
        "uses": uses,
        "node_types": dict(sorted(types.items())),
        "defs": sorted({n.name for n in nodes if n.name is not None}),
        "protos": [s.name for s in statements if isinstance(s, ProtoDeclaration)],
        "externprotos": [s.name for s in statements if isinstance(s, ExternProtoDeclaration)],
        "routes": sum(isinstance(s, Route) for s in statements),
        "interpolators": sum(c for t, c in types.items() if t.endswith("Interpolator")),
        "timesensors": types.get("TimeSensor", 0),
        "scripts": types.get("Script", 0),
        "warnings": len(scene.diagnostics),
    }


def _decl_nodes(proto: ProtoDeclaration) -> list[Node]:
    nodes: list[Node] = []
    for decl in proto.interface:
        if isinstance(decl.value, Node):
            nodes.append(decl.value)
        elif isinstance(decl.value, list):
            nodes.extend(v for v in decl.value if isinstance(v, Node))
    return nodes


def format_info(info: dict[str, Any]) -> str:
    lines = [
        f"file:           {info['file']}",
        f"header:         {info['header']}",
        f"nodes:          {info['nodes']} ({info['uses']} USE)",
        f"DEF names:      {len(info['defs'])}",
        f"PROTOs:         {len(info['protos'])} {' '.join(info['protos'])}".rstrip(),
        f"EXTERNPROTOs:   {len(info['externprotos'])} {' '.join(info['externprotos'])}".rstrip(),
        f"ROUTEs:         {info['routes']}",
        f"Interpolators:  {info['interpolators']}",
        f"TimeSensors:    {info['timesensors']}",
        f"Scripts:        {info['scripts']}",
        f"warnings:       {info['warnings']}",
        "node types:",
    ]
    width = max((len(t) for t in info["node_types"]), default=0)
    lines.extend(f"  {t:<{width}}  {c}" for t, c in info["node_types"].items())
    return "\n".join(lines)
