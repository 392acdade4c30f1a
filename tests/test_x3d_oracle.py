"""tovrmlx3d reading our X3D output (XML and classic encodings) sees the world our reader sees in the original .wrl: the same
node counts per type, DEF names and ROUTE count (the comparison of tests/test_differential.py,
with its ORACLE_NOTES normalisations), less what the writer reported dropping (X103, X105,
X107), with our ID escapes undone.

tovrmlx3d drops a ProtoInstance of an EXTERNPROTO it cannot load unless the instance names its
``containerField`` (it cannot know the default); our writer always names it.
"""

from __future__ import annotations

from collections import Counter

import pytest
from oracle import TOVRMLX3D, Summary
from test_differential import Ours, compare, oracle, ours, unknown_to_tovrmlx3d
from x3d_helpers import as_written

import vrmltools
from corpus import ids, vrml97_files
from vrmltools.model.scene import Scene
from vrmltools.x3d.classic import ClassicWriter
from vrmltools.x3d.ids import decode_id
from vrmltools.x3d.writer import X3dWriter, serialize

FILES = vrml97_files()
CYCLES = "Cycles in VRML/X3D graph"
pytestmark = [
    pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d (Debian view3dscene) not installed"),
    pytest.mark.skipif(not FILES, reason="../shared/corpus is absent"),
]


def expected(scene: Scene, writer: X3dWriter, theirs: Summary) -> Ours:
    """Our counts of the original, less what the writer reported dropping."""
    return ours(as_written(scene, writer), unknown_to_tovrmlx3d(theirs))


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


@pytest.mark.parametrize("encoding", ["xml", "classic"])
@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_tovrmlx3d_reads_our_x3d_as_the_original(entry, encoding, tmp_path):
    scene = vrmltools.load(entry.path)
    writer = X3dWriter(scene.filename)
    root = writer.document(scene)
    if encoding == "xml":
        out = tmp_path / "world.x3d"
        out.write_bytes(serialize(root))
    else:
        out = tmp_path / "world.x3dv"
        out.write_text(ClassicWriter().document(root), encoding="utf-8")
    theirs = decoded(oracle(out))
    if any(CYCLES in w for w in theirs.warnings):
        pytest.skip("tovrmlx3d drops a Script that USEs itself (ORACLE_NOTES D2)")
    compare(theirs, expected(scene, writer, theirs))
