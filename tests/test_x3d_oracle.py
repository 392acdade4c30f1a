"""tovrmlx3d reading our X3D output sees the world our reader sees in the original .wrl: the same
node counts per type, DEF names and ROUTE count (the comparison of tests/test_differential.py,
with its ORACLE_NOTES normalisations), less what the writer reported dropping (X103, X105,
X107), with our ID escapes undone.

tovrmlx3d drops a ProtoInstance of an EXTERNPROTO it cannot load unless the instance names its
``containerField`` (it cannot know the default); our writer always names it.
"""

from __future__ import annotations

from collections import Counter
from copy import deepcopy
from typing import Any

import pytest
from oracle import TOVRMLX3D, Summary
from test_differential import Ours, compare, oracle, ours, unknown_to_tovrmlx3d

import vrmltools
from corpus import ids, vrml97_files
from vrmltools.model.scene import Scene, Untyped
from vrmltools.x3d.ids import decode_id
from vrmltools.x3d.writer import X3dWriter, serialize

FILES = vrml97_files()
CYCLES = "Cycles in VRML/X3D graph"
pytestmark = [
    pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d (Debian view3dscene) not installed"),
    pytest.mark.skipif(not FILES, reason="../shared/corpus is absent"),
]


def pruned(scene: Scene, writer: X3dWriter) -> Scene:
    """A copy of the scene without what the writer dropped, at the places it dropped it."""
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
    return copy


def expected(scene: Scene, writer: X3dWriter, theirs: Summary) -> Ours:
    """Our counts of the original, less what the writer reported dropping."""
    mine = ours(pruned(scene, writer), unknown_to_tovrmlx3d(theirs))
    mine.route_count -= sum(d.code == "X105" for d in writer.diagnostics)
    return mine


def decoded(theirs: Summary) -> Summary:
    names = frozenset(decode_id(n, theirs.def_names) for n in theirs.def_names)
    counts = Counter({decode_id(k): v for k, v in theirs.node_counts.items()})
    return Summary(
        dict(counts),
        names,
        theirs.route_count,
        theirs.proto_names,
        dropped_routes=theirs.dropped_routes,
        warnings=theirs.warnings,
    )


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_tovrmlx3d_reads_our_x3d_as_the_original(entry, tmp_path):
    scene = vrmltools.load(entry.path)
    writer = X3dWriter(scene.filename)
    out = tmp_path / "world.x3d"
    out.write_bytes(serialize(writer.document(scene)))
    theirs = decoded(oracle(out))
    if any(CYCLES in w for w in theirs.warnings):
        pytest.skip("tovrmlx3d drops a Script that USEs itself (ORACLE_NOTES D2)")
    compare(theirs, expected(scene, writer, theirs))
