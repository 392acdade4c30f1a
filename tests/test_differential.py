"""Differential test against Castle Game Engine's ``tovrmlx3d``: for every corpus file both read,
node counts per type, the set of DEF names and the number of ROUTEs agree -- for the original
file and for our rewrite of it.

Where tovrmlx3d systematically differs it is normalised as ``tests/ORACLE_NOTES.md`` explains
(the D-numbers below); a file it cannot read completely is skipped with its reason.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

import pytest
from oracle import TOVRMLX3D, OracleFailed, Summary, builtin_urn_type, tovrmlx3d_summary

import vrmltools
from corpus import entries, ids
from vrmltools.model.scene import (
    ExternProtoDeclaration,
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    walk_statements,
)

FILES = [e for e in entries() if e.dialect == "vrml97"]
pytestmark = [
    pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d (Debian view3dscene) not installed"),
    pytest.mark.skipif(not FILES, reason="../shared/corpus is absent"),
]


UNKNOWN = re.compile(r'Unknown node of type "([^"]+)"')


@dataclass
class Ours:
    node_counts: Counter[str]
    def_names: set[str]
    route_count: int


def places(scene: Scene) -> list[Node]:
    """Every place a node is written (itself or USE): the oracle's counting rule."""
    out: list[Node] = []
    for item in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(item, Node):
            out.extend(item.child_nodes())
        elif isinstance(item, ProtoDeclaration):
            out.extend(n for n in item.body if isinstance(n, Node))
            for decl in item.interface:
                out.extend(_nodes(decl.value))
    out.extend(n for n in scene.statements if isinstance(n, Node))
    return out


def _nodes(value: object) -> list[Node]:
    if isinstance(value, Node):
        return [value]
    return [v for v in value if isinstance(v, Node)] if isinstance(value, list) else []


def unknown_to_tovrmlx3d(theirs: Summary) -> set[str]:
    """Node types tovrmlx3d does not know (it warns ``Unknown node of type "T"``)."""
    return {m.group(1) for w in theirs.warnings for m in UNKNOWN.finditer(w)}


def hidden_by_unknown(scene: Scene, unknown: set[str]) -> set[int]:
    """Nodes inside nodes of a type tovrmlx3d does not know: it drops their content (D6)."""
    hidden: set[int] = set()

    def hide(node: Node) -> None:
        for child in node.child_nodes():
            if id(child) not in hidden:
                hidden.add(id(child))
                hide(child)

    for item in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(item, Node) and item.spec is None and item.type in unknown:
            hide(item)
    return hidden


def urn_types(scene: Scene) -> dict[str, str]:
    """EXTERNPROTOs that tovrmlx3d resolves to a built-in node by URN (D5)."""
    found = {}
    for item in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(item, ExternProtoDeclaration):
            for url in item.urls:
                if builtin_urn_type(url):
                    found[item.name] = builtin_urn_type(url)
                    break
    return found  # type: ignore[return-value]


def ours(scene: Scene, unknown: set[str]) -> Ours:
    hidden = hidden_by_unknown(scene, unknown)
    renamed = urn_types(scene)
    counts = Counter(renamed.get(n.type, n.type) for n in places(scene) if id(n) not in hidden)
    defs = {
        n.name
        for n in walk_statements(scene.statements, protos=True, unique=True)
        if isinstance(n, Node) and n.name is not None and id(n) not in hidden
    }
    routes = sum(isinstance(s, Route) for s in walk_statements(scene.statements, protos=True))
    return Ours(counts, defs, routes)


def compare(theirs: Summary, mine: Ours) -> None:
    assert dict(mine.node_counts) == theirs.node_counts
    assert mine.def_names == set(theirs.def_names)
    assert mine.route_count == theirs.route_count + theirs.dropped_routes  # D7


def oracle(path: object) -> Summary:
    try:
        return tovrmlx3d_summary(path, fix_lod_level=True)  # D1
    except OracleFailed as failure:
        pytest.skip(f"tovrmlx3d cannot read it (ORACLE_NOTES D2/D12): {failure.message[:160]}")


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_counts_agree_with_tovrmlx3d_on_the_original(entry):
    scene, _ = vrmltools.read(entry.path)
    if scene is None:
        pytest.skip("our reader reports errors in this file (tested in test_broken)")
    theirs = oracle(entry.path)
    compare(theirs, ours(scene, unknown_to_tovrmlx3d(theirs)))


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_counts_agree_with_tovrmlx3d_on_our_rewrite(entry, tmp_path):
    scene, _ = vrmltools.read(entry.path)
    if scene is None:
        pytest.skip("our reader reports errors in this file (tested in test_broken)")
    rewritten = tmp_path / entry.path.name.removesuffix(".gz")
    rewritten.write_text(vrmltools.dump(scene), encoding="utf-8")
    theirs = oracle(rewritten)
    compare(theirs, ours(scene, unknown_to_tovrmlx3d(theirs)))
