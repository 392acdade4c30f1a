"""X_ITE as a second differential-test oracle (tests/xite_oracle.py, tests/ORACLE_NOTES.md "X_ITE
as an oracle"), over every file of ``../shared/corpus``:

(a) X_ITE's reading of each VRML97 and X3D XML file agrees with ours: node counts per type, DEF
    names and count, USE count, ROUTE count, PROTO and EXTERNPROTO names, after the
    normalisations of the notes (X1-X6); files one reader refuses and the other reads are the
    documented ones;
(b) our X3D XML (``vrmltools x3d``) of each VRML97 world, read by X_ITE, gives the counts X_ITE
    reads from the original;
(c) X_ITE's X3D XML of each world (what x3d-tidy writes), read by our X3D reader, gives the
    counts our reader reads from the original;
and X_ITE's behaviours the normalisations rest on, pinned on small hand-written worlds.

Each set of files goes through one ``node`` process for the whole session (two run at once);
the tests skip when ``node`` or the npm install in tests/xite is absent.
"""

from __future__ import annotations

import gzip
import os
import re
import shutil
import time
from collections import Counter
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from x3d_helpers import as_written
from xite_oracle import (
    XITE,
    XITE_MISSING,
    Job,
    Run,
    XiteFailed,
    XiteSummary,
    x3d_tidy,
    xite_summaries,
)

import vrmltools
from corpus import Entry, entries, ids, vrml97_files
from vrmltools.model.scene import (
    ExternProtoDeclaration,
    Node,
    ProtoDeclaration,
    Route,
    Scene,
    Untyped,
)
from vrmltools.x3d.ids import decode_id
from vrmltools.x3d.tables import HANIM_NODES
from vrmltools.x3d.writer import X3dWriter, serialize

ALL = entries()
READ = [e for e in ALL if e.dialect in ("vrml97", "x3d-xml")]  # what our reader takes
WORLDS = vrml97_files()  # what test_x3d_oracle writes as X3D
needs_corpus = pytest.mark.skipif(not ALL, reason="../shared/corpus is absent")

#: Files one reader refuses and the other reads (notes, "Refusals"): "ours" = only we refuse.
REFUSED_BY_ONE: dict[str, str] = {
    # X_ITE drops a node type it does not know, then fails on a ROUTE to its DEF (X1)
    "animated/castle-demo-models/background/background_animate_colors.wrl": "xite",
    "broken/castle-demo-models/vrml_2/castle_extensions/logger_nodes.wrl": "xite",
    "broken/titania/Interpolation/SplineScalarInterpolator.wrl": "xite",
    # X_ITE cannot skip an unknown node whose field values are bare words (CosmoWorlds)
    "animated/titania/3rd_Party/TipperTruck/stage/krkipper1.wrl": "xite",
    # IS of a field to an eventIn: VRML97 4.8.3 forbids it; we warn (V503), X_ITE refuses
    "proto/castle-demo-models/prototypes/proto_other.wrl": "xite",
    # an exposedField foo and an eventIn set_foo in one PROTO: we refuse, X_ITE reads it
    "broken/openvrml/tests/vrml97/bad/proto-eventin-conflict.wrl": "ours",
}
#: X3D classic (``#X3D`` header) files, which we refuse by design, that X_ITE cannot read either
#: (CADLayer.visible is MFBool in X3D 3, SFBool in X3D 4 and X_ITE)
X3D_CLASSIC_UNREAD = {"x3d/xj3d/cad/FoldingTrailer.x3dv"}

#: (a) files whose counts differ for a reason no normalisation covers (notes, X7).
KNOWN_A: dict[str, str] = {
    "x3d/castle-demo-models/x3d/hanimmotion_containerfield.x3d": (
        "X_ITE drops an HAnimMotion child of a Group: its default containerField motions is not"
        " a Group field (Castle and our reader take children)"
    ),
}
#: (c) files whose X_ITE XML our reader cannot compare (notes, X8).
KNOWN_C: dict[str, str] = {
    "general/titania/Basic/Comments.wrl": (
        "X_ITE writes a PROTO named Test-utf8-<äöü&> as an element <Test-utf8-<äöü&>>: not XML"
    ),
}

_NUMBERED = re.compile(r"^_\d+$")


# ---------------------------------------------------------------------------------------------
# The runs: one node process per set of files, two at once, once per session


@dataclass
class Runs:
    originals: Run  # every corpus file, X_ITE also writing its X3D XML of each
    ours: Run  # our X3D XML of every VRML97 world
    theirs_x3d: dict[str, Path]  # rel -> X_ITE's X3D XML of the original
    our_x3d: dict[str, Path]  # rel -> our X3D XML
    writer_dropped: dict[str, bool]  # rel -> whether our writer reported dropping anything
    write_seconds: float = 0.0

    def original(self, entry: Entry) -> XiteSummary:
        return self.originals.summaries[os.fspath(entry.path)]


@pytest.fixture(scope="session")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Runs:
    if XITE is None:
        pytest.skip(f"X_ITE oracle: {XITE_MISSING}")
    if not ALL:
        pytest.skip("../shared/corpus is absent")
    root = tmp_path_factory.mktemp("xite")
    theirs = {e.rel: root / "theirs" / f"{i:03d}.x3d" for i, e in enumerate(ALL)}
    (root / "theirs").mkdir()
    (root / "ours").mkdir()
    jobs = [Job(e.path, theirs[e.rel]) for e in ALL]
    with ThreadPoolExecutor(2) as pool:
        originals = pool.submit(xite_summaries, jobs)
        ours, dropped, seconds = _write_ours(root / "ours")  # meanwhile, on the other core
        ours_run = pool.submit(xite_summaries, list(ours.values()))
        try:
            first, second = originals.result(), ours_run.result()
        except XiteFailed as failure:
            pytest.skip(f"X_ITE oracle: {failure.message}")
    return Runs(first, second, theirs, ours, dropped, write_seconds=seconds)


def _write_ours(folder: Path) -> tuple[dict[str, Path], dict[str, bool], float]:
    start = time.perf_counter()
    out: dict[str, Path] = {}
    dropped: dict[str, bool] = {}
    for i, entry in enumerate(WORLDS):
        scene = read(entry)
        if scene is None:
            continue
        writer = X3dWriter(scene.filename)
        path = folder / f"{i:03d}.x3d"
        path.write_bytes(serialize(writer.document(scene)))
        out[entry.rel] = path
        dropped[entry.rel] = bool(
            writer.dropped or writer.dropped_fields or writer.clamps or _lost_routes(writer)
        )
    return out, dropped, time.perf_counter() - start


def _lost_routes(writer: X3dWriter) -> bool:
    return any(element.getparent() is None for element, _ in writer.routes)


# ---------------------------------------------------------------------------------------------
# Our counts, by the rules of summarize.js, less what X_ITE reported dropping


@dataclass
class Counts:
    node_counts: dict[str, int]
    def_names: frozenset[str]
    def_count: int
    use_count: int
    route_count: int
    proto_names: frozenset[str]
    externproto_names: frozenset[str]

    @classmethod
    def of(cls, summary: XiteSummary) -> Counts:
        return cls(
            summary.node_counts,
            summary.def_names,
            summary.def_count,
            summary.use_count,
            summary.route_count,
            summary.proto_names,
            summary.externproto_names,
        )


def _event(name: str) -> str:
    """A ROUTE field name as X_ITE keys ROUTEs: an exposedField by any of its three names."""
    return name.removeprefix("set_").removesuffix("_changed")


class _Counter:
    def __init__(
        self, dropped: XiteSummary | None, renames: dict[str, str], skip: set[str]
    ) -> None:
        # what X_ITE reported dropping: nodes of types it does not know, with what they hold
        # (X1), and the values of fields it does not know (X2)
        self.unknown_types = dropped.unknown_node_types() if dropped is not None else set()
        self.unknown_fields = dropped.unknown_fields() if dropped is not None else set()
        self.renames = renames
        self.skip = skip  # PROTOs our X3D reader declared itself (H-Anim)
        self.nodes: Counter[str] = Counter()
        self.defs: set[str] = set()
        self.def_count = 0
        self.use_count = 0
        self.routes: set[tuple[object, ...]] = set()
        self.protos: set[str] = set()
        self.externprotos: set[str] = set()
        self.seen: set[int] = set()

    def statements(self, statements: Iterable[Any], scope: int) -> None:
        for item in statements:
            if isinstance(item, Node):
                self.node(item, scope)
            elif isinstance(item, Route):
                src, dst = item.source_node, item.target_node
                self.routes.add(
                    (
                        scope,
                        id(src) if src is not None else item.source,
                        _event(item.source_field),
                        id(dst) if dst is not None else item.target,
                        _event(item.target_field),
                    )
                )
            elif isinstance(item, ProtoDeclaration):
                if item.name in self.skip:
                    continue
                self.protos.add(item.name)
                for decl in item.interface:
                    self.value(decl.value, scope)
                self.statements(item.body, id(item))
            elif isinstance(item, ExternProtoDeclaration):
                self.externprotos.add(item.name)

    def value(self, value: Any, scope: int) -> None:
        if isinstance(value, Untyped):
            value = value.items
        if isinstance(value, Node):
            self.node(value, scope)
        elif isinstance(value, list):
            for item in value:
                if isinstance(item, Node):
                    self.node(item, scope)

    def node(self, node: Node, scope: int) -> None:
        if node.type in self.unknown_types:
            return  # nodes DEF'd inside are not placed here; a USE elsewhere still is
        self.nodes[self.renames.get(node.type, node.type)] += 1
        if id(node) in self.seen:
            self.use_count += 1
            return
        self.seen.add(id(node))
        if node.name is not None:
            self.defs.add(node.name)
            self.def_count += 1
        for name, value in node.fields.items():
            if (node.type, name) not in self.unknown_fields:
                self.value(value, scope)
        for decl in node.interface:
            self.value(decl.value, scope)
        self.statements(node.statements, scope)


def hanim_declared(scene: Scene, theirs: XiteSummary) -> dict[str, str]:
    """The H-Anim PROTOs our X3D reader declared for X3D HAnim nodes, which X_ITE reads as
    built-in nodes (X5): PROTO name -> X3D node type."""
    declared = {}
    for item in scene.statements:
        if not isinstance(item, ProtoDeclaration) or item.name not in HANIM_NODES:
            continue
        if item.name not in theirs.proto_names:
            declared[item.name] = HANIM_NODES[item.name]
    return declared


def ours(scene: Scene, theirs: XiteSummary | None = None, *, x3d: bool = False) -> Counts:
    """Our counts of ``scene``; with ``theirs``, less what X_ITE reported dropping from it."""
    renames = hanim_declared(scene, theirs) if x3d and theirs is not None else {}
    counter = _Counter(theirs, renames, set(renames))
    counter.statements(scene.statements, 0)
    routes = len(counter.routes) - (theirs.bad_routes() if theirs is not None else 0)
    return Counts(
        dict(counter.nodes),
        frozenset(counter.defs),
        counter.def_count,
        counter.use_count,
        routes,
        frozenset(counter.protos),
        frozenset(counter.externprotos),
    )


def compare(mine: Counts, theirs: Counts, what: str = "X_ITE") -> None:
    assert mine.node_counts == theirs.node_counts, f"node counts: ours vs {what}"
    assert mine.def_names == theirs.def_names, f"DEF names: ours vs {what}"
    assert mine.def_count == theirs.def_count, f"DEF count: ours vs {what}"
    assert mine.use_count == theirs.use_count, f"USE count: ours vs {what}"
    assert mine.route_count == theirs.route_count, f"ROUTE count: ours vs {what}"
    assert mine.proto_names == theirs.proto_names, f"PROTO names: ours vs {what}"
    assert mine.externproto_names == theirs.externproto_names, f"EXTERNPROTO names: {what}"


def decoded(theirs: XiteSummary) -> Counts:
    """X_ITE's reading of our X3D with our ID escapes (``X.2``, ``_x0025_``) undone."""
    return Counts(
        dict(_decoded_counts(theirs)),
        frozenset(decode_id(n, theirs.def_names) for n in theirs.def_names),
        theirs.def_count,
        theirs.use_count,
        theirs.route_count,
        frozenset(decode_id(n) for n in theirs.proto_names),
        frozenset(decode_id(n) for n in theirs.externproto_names),
    )


def _decoded_counts(theirs: XiteSummary) -> Counter[str]:
    counts: Counter[str] = Counter()
    for name, count in theirs.node_counts.items():
        counts[decode_id(name)] += count
    return counts


_READ_OK: dict[str, bool] = {}


def read(entry: Entry) -> Scene | None:
    """``vrmltools.read``; whether it read the file is kept for test_refusals."""
    scene, _ = vrmltools.read(entry.path)
    _READ_OK[entry.rel] = scene is not None
    return scene


_COUNTS: dict[str, Counts | None] = {}


def counts_of(entry: Entry, runs: Runs) -> Counts | None:
    """Our counts of a corpus file, less what X_ITE dropped from it (None: we refuse it); read
    once for (a) and (c)."""
    if entry.rel not in _COUNTS:
        scene = read(entry)
        theirs = runs.original(entry)
        x3d = entry.dialect == "x3d-xml"
        _COUNTS[entry.rel] = None if scene is None else ours(scene, theirs, x3d=x3d)
    return _COUNTS[entry.rel]


def _skip_unread(entry: Entry, theirs: XiteSummary) -> None:
    if not theirs.ok:
        pytest.skip(f"X_ITE cannot read it: {theirs.reason[:200]}")


def holds_unless_known(known: dict[str, str], entry: Entry, check: Callable[[], None]) -> None:
    """``check()`` passes, or, for a documented fault of X_ITE's (``known``), still fails: a
    fixed one shows."""
    if entry.rel not in known:
        check()
        return
    with pytest.raises(AssertionError):
        check()


def read_by_both(entry: Entry, runs: Runs) -> Counts:
    """Our counts of a file X_ITE reads too; skipped where one of the two refuses it
    (``test_refusals_are_the_known_ones`` holds those)."""
    _skip_unread(entry, runs.original(entry))
    mine = counts_of(entry, runs)
    if mine is None:
        pytest.skip("our reader reports errors in this file (see test_refusals_are_the_known_ones)")
    return mine


# ---------------------------------------------------------------------------------------------
# (a) the original


@needs_corpus
@pytest.mark.parametrize("entry", READ, ids=ids(READ))
def test_counts_agree_with_xite_on_the_original(entry: Entry, runs: Runs) -> None:
    theirs = runs.original(entry)
    mine = read_by_both(entry, runs)
    holds_unless_known(KNOWN_A, entry, lambda: compare(mine, Counts.of(theirs)))


@needs_corpus
def test_refusals_are_the_known_ones(runs: Runs) -> None:
    """Where only one of the two readers refuses a file, it is a documented case."""
    found: dict[str, str] = {}
    for entry in ALL:
        theirs = runs.original(entry)
        mine = entry.dialect in ("vrml97", "x3d-xml") and (
            _READ_OK[entry.rel] if entry.rel in _READ_OK else read(entry) is not None
        )
        if mine != theirs.ok:
            found[entry.rel] = "ours" if theirs.ok else "xite"
    classic = {e.rel for e in ALL if e.dialect == "x3d-classic"}
    assert {r: w for r, w in found.items() if r not in classic} == REFUSED_BY_ONE
    assert classic - set(found) == X3D_CLASSIC_UNREAD
    assert all(found[r] == "ours" for r in classic - X3D_CLASSIC_UNREAD)


# ---------------------------------------------------------------------------------------------
# (b) our X3D XML, read by X_ITE


@needs_corpus
@pytest.mark.parametrize("entry", WORLDS, ids=ids(WORLDS))
def test_xite_reads_our_x3d_as_the_original(entry: Entry, runs: Runs) -> None:
    if entry.rel not in runs.our_x3d:
        pytest.skip("our reader reports errors in this file (tested in test_broken)")
    original = runs.original(entry)
    theirs = runs.ours.summaries[os.fspath(runs.our_x3d[entry.rel])]
    if not theirs.ok:
        assert not original.ok, f"X_ITE reads the original, not our X3D: {theirs.reason}"
        pytest.skip(f"X_ITE cannot read it as .wrl or as our .x3d: {theirs.reason[:200]}")
    assert theirs.encoding == "XML"
    if original.ok and not original.dropped_anything() and not runs.writer_dropped[entry.rel]:
        compare(decoded(theirs), Counts.of(original), "X_ITE on the original")
        return
    # X_ITE left out part of the .wrl (X3D-only nodes in VRML 2.0 ...), or cannot read it, or
    # our writer reported dropping something: what it read is our scene as written
    scene = vrmltools.load(entry.path)
    writer = X3dWriter(scene.filename)
    writer.document(scene)
    compare(ours(as_written(scene, writer), theirs), decoded(theirs), "X_ITE on our X3D")


# ---------------------------------------------------------------------------------------------
# (c) X_ITE's X3D XML, read by our X3D reader


def _names(names: Iterable[str], renamed: dict[str, str | None]) -> frozenset[str]:
    """DEF names X_ITE wrote, as the file wrote them (X4); X_ITE's `_N` names left out, since
    its writer drops them where nothing USEs them."""
    out = set()
    for name in names:
        name = renamed.get(name, name) or ""
        if name and not _NUMBERED.match(name):
            out.add(name)
    return frozenset(out)


def _renamed_counts(counts: dict[str, int], renamed: dict[str, str | None]) -> dict[str, int]:
    out: Counter[str] = Counter()
    for name, count in counts.items():
        out[renamed.get(name) or name] += count
    return dict(out)


@needs_corpus
@pytest.mark.parametrize("entry", WORLDS, ids=ids(WORLDS))
def test_our_reader_reads_xite_x3d_as_the_original(entry: Entry, runs: Runs) -> None:
    original = runs.original(entry)
    mine = read_by_both(entry, runs)
    holds_unless_known(KNOWN_C, entry, lambda: _agrees_with_xite_x3d(mine, runs, entry, original))


def _agrees_with_xite_x3d(mine: Counts, runs: Runs, entry: Entry, original: XiteSummary) -> None:
    x3d = runs.theirs_x3d[entry.rel]
    back, diagnostics = vrmltools.read(x3d)
    assert back is not None, [str(d) for d in diagnostics if d.is_error][:3]
    theirs = ours(back)
    renamed = original.renamed
    unknown = original.unknown_node_types()
    # X_ITE writes an MFNode item it dropped (X1) as <NULL/>, which we keep as a node NULL
    counts = {k: v for k, v in theirs.node_counts.items() if not (k == "NULL" and unknown)}
    assert mine.node_counts == _renamed_counts(counts, renamed)
    assert _names(mine.def_names, {}) == _names(theirs.def_names, renamed)
    assert mine.use_count == theirs.use_count
    assert mine.route_count == theirs.route_count
    assert mine.proto_names == {renamed.get(n) or n for n in theirs.proto_names}
    assert mine.externproto_names == {renamed.get(n) or n for n in theirs.externproto_names}


# ---------------------------------------------------------------------------------------------
# x3d-tidy's command line


@needs_corpus
def test_x3d_tidy_writes_what_x_ite_reads(runs: Runs, tmp_path: Path) -> None:
    """x3d-tidy (X_ITE's converter) on a few small worlds: its X3D XML is X_ITE's, which our
    reader reads as the original (as in (c))."""
    picked = [
        e
        for e in WORLDS
        if runs.original(e).ok
        and not runs.original(e).dropped_anything()
        and e.path.stat().st_size < 20_000
        and e.rel in runs.our_x3d
    ][:: max(1, len(WORLDS) // 12)][:8]
    assert picked
    pairs = [(e.path, tmp_path / f"{i}.x3d") for i, e in enumerate(picked)]
    x3d_tidy(pairs)
    for entry, (_, out) in zip(picked, pairs, strict=True):
        text = out.read_text("utf-8")
        assert "x3d-tidy V3.0.10" in text
        back = vrmltools.load(out)
        mine = ours(vrmltools.load(entry.path))
        theirs = ours(back)
        renamed = runs.original(entry).renamed
        assert mine.node_counts == _renamed_counts(theirs.node_counts, renamed), entry.rel
        assert mine.route_count == theirs.route_count, entry.rel


# ---------------------------------------------------------------------------------------------
# X_ITE's behaviours the normalisations rest on, on small worlds (one node process)

H = "#VRML V2.0 utf8\n"
PINNED: dict[str, str] = {
    "basic.wrl": H
    + """
PROTO Ball [ field SFFloat r 1 ] { Transform { children Shape { geometry Sphere { radius IS r } } } }
DEF T Transform { children [ DEF S Shape { geometry Box {} } ] }
Transform { children [ USE S ] }
DEF B Ball { r 2 }
DEF TS TimeSensor {}
ROUTE TS.enabled_changed TO TS.set_loop
""",
    "duplicate_def.wrl": H + "DEF A Group {}\nDEF A Transform {}\nGroup { children USE A }\n",
    "defaults.wrl": H
    + """
PROTO App [] { Appearance {} }
PROTO Cyl [ field SFNode app App {} ] { Shape { appearance IS app } }
PROTO Base [ field SFNode app App {} ] { Cyl { app IS app } }
Base {}
Base { app App {} }
""",
    "unknown_node.wrl": H + "DEF U Zork { children [ DEF S Shape {} ] }\nGroup {}\n",
    "x3d_node_in_vrml97.wrl": H + "WorldInfo { metadata MetadataString {} }\n",
    "x3d_node_in_x3d.x3dv": "#X3D V3.3 utf8\nPROFILE Immersive\nWorldInfo { metadata MetadataString {} }\n",
    "route_to_dropped.wrl": H + "DEF U Zork {}\nDEF T TimeSensor {}\nROUTE T.isActive TO U.on\n",
    "route_unknown_field.wrl": H + "DEF T TimeSensor {}\nROUTE T.nothing TO T.set_loop\n",
    "route_twice.wrl": H
    + "DEF T Transform {}\nROUTE T.translation TO T.set_translation\n"
    + "ROUTE T.translation_changed TO T.translation\n",
    "unknown_field.wrl": H + "Shape { apperance Appearance {} geometry Box {} }\n",
    "proto_twice.wrl": H + "PROTO P [] { Group {} }\nP {}\nPROTO P [] { Transform {} }\nP {}\n",
    "use_of_dropped.wrl": H + "DEF U Zork {}\nTransform { children USE U }\n",
    "use_inside_dropped.wrl": H
    + "Zork { children DEF G Group {} }\nTransform { children USE G }\n",
    "vrml1.wrl": "#VRML V1.0 ascii\nSeparator { Cube {} }\n",
    "no_header.wrl": "Transform { children Shape { geometry Box {} } }\n",
    "is_field_to_eventin.wrl": H
    + "PROTO P [ eventIn SFVec3f e ] { Group { bboxCenter IS e } }\nP {}\n",
    "lod_level.wrl": H + "LOD { range [ 10 ] level [ Group {} DEF W WorldInfo {} ] }\n",
    "route_before_def.wrl": H
    + "DEF T TimeSensor {}\nROUTE T.isActive TO V.set_bind\nDEF V Viewpoint {}\n",
    "numbered_defs.wrl": H + "DEF _1 Group {}\nDEF _7 Transform {}\nGroup { children USE _7 }\n",
    "empty_urls.wrl": H + "EXTERNPROTO E [] []\nE {}\n",
    "empty_url.x3d": "<X3D profile='Immersive' version='3.3'><Scene>"
    "<ExternProtoDeclare name='E' url=''/><ExternProtoDeclare name='F' url='\"f.wrl\"'/>"
    "</Scene></X3D>",
    "is_field_to_eventin.x3d": "<X3D profile='Immersive' version='3.3'><Scene><ProtoDeclare name='P'>"
    "<ProtoInterface><field name='e' type='SFVec3f' accessType='inputOnly'/></ProtoInterface>"
    "<ProtoBody><Group><IS><connect nodeField='bboxCenter' protoField='e'/></IS></Group>"
    "</ProtoBody></ProtoDeclare><ProtoInstance name='P'/></Scene></X3D>",
}
#: Not UTF-8: byte 0xF6 is Windows-1252's o-umlaut
PINNED_BYTES: dict[str, bytes] = {"windows_1252.wrl": H.encode() + b"DEF M\xf6 Group {}\n"}


@pytest.fixture(scope="module")
def pinned(tmp_path_factory: pytest.TempPathFactory) -> dict[str, XiteSummary]:
    """Every PINNED world read by X_ITE in one process; X_ITE's X3D XML of each is written
    beside it (``NAME.xite.x3d``)."""
    if XITE is None:
        pytest.skip(f"X_ITE oracle: {XITE_MISSING}")
    root = tmp_path_factory.mktemp("xite-pinned")
    data = {name: text.encode("utf-8") for name, text in PINNED.items()}
    data |= PINNED_BYTES
    data["basic.wrl.gz"] = gzip.compress(data["basic.wrl"])
    for name, content in data.items():
        (root / name).write_bytes(content)
    jobs = [Job(root / name, root / f"{name}.xite.x3d") for name in data]
    try:
        run = xite_summaries(jobs)
    except XiteFailed as failure:
        pytest.skip(f"X_ITE oracle: {failure.message}")
    assert run.processes == 1
    return {name: run.summaries[os.fspath(root / name)] for name in data}


def test_basic_world(pinned: dict[str, XiteSummary]) -> None:
    basic = pinned["basic.wrl"]
    assert basic.ok and basic.encoding == "VRML" and basic.version == "2.0"
    assert basic.node_counts == {
        "Transform": 3,
        "Shape": 3,
        "Box": 1,
        "Sphere": 1,
        "Ball": 1,
        "TimeSensor": 1,
    }
    assert basic.def_names == {"T", "S", "B", "TS"}
    assert (basic.def_count, basic.use_count, basic.route_count) == (4, 1, 1)
    assert basic.proto_names == {"Ball"} and basic.messages == ()
    gz = pinned["basic.wrl.gz"]
    assert (gz.node_counts, gz.def_names, gz.route_count) == (
        basic.node_counts,
        basic.def_names,
        basic.route_count,
    )
    assert Counts.of(basic) == ours(vrmltools.parse(PINNED["basic.wrl"]))


def test_duplicate_def_is_renamed_and_undone(pinned: dict[str, XiteSummary]) -> None:
    # X4: X_ITE renames the earlier node A_1; the summary gives the names as written
    s = pinned["duplicate_def.wrl"]
    assert s.def_names == {"A"} and s.def_count == 2
    assert s.renamed == {"A_1": "A"}
    assert s.node_counts == {"Group": 2, "Transform": 2}


def test_defaults_are_shared_not_counted_per_instance(pinned: dict[str, XiteSummary]) -> None:
    # an instance not setting a field holds its PROTO's default node, not a copy
    s = pinned["defaults.wrl"]
    assert s.node_counts == {"App": 3, "Appearance": 1, "Base": 2, "Cyl": 1, "Shape": 1}
    assert s.def_names == frozenset() and s.use_count == 0
    assert set(s.renamed.values()) <= {None}
    assert Counts.of(s) == ours(vrmltools.parse(PINNED["defaults.wrl"]))


def test_unknown_nodes_are_dropped_with_their_content(pinned: dict[str, XiteSummary]) -> None:
    # X1: unlike tovrmlx3d, which keeps the element, X_ITE keeps nothing of it
    s = pinned["unknown_node.wrl"]
    assert s.ok and s.node_counts == {"Group": 1} and s.def_names == frozenset()
    assert s.unknown_node_types() == {"Zork"}
    # X3D-only nodes are unknown in VRML 2.0 files, known in X3D ones
    vrml = pinned["x3d_node_in_vrml97.wrl"]
    assert vrml.node_counts == {"WorldInfo": 1}
    assert vrml.unknown_node_types() == {"MetadataString"}
    x3d = pinned["x3d_node_in_x3d.x3dv"]
    assert x3d.node_counts == {"WorldInfo": 1, "MetadataString": 1}
    assert x3d.version == "3.3" and x3d.messages == ()
    # a ROUTE to a dropped node fails the file; a USE of one is dropped with a warning
    route = pinned["route_to_dropped.wrl"]
    assert not route.ok and "Unknown named or imported node 'U'" in route.reason
    use = pinned["use_of_dropped.wrl"]
    assert use.node_counts == {"Transform": 1} and use.unknown_uses() == {"U"}
    assert Counts.of(use) == ours(vrmltools.parse(PINNED["use_of_dropped.wrl"]), use)
    # a node DEF'd inside one is not placed there, but a USE of it elsewhere is
    inner = pinned["use_inside_dropped.wrl"]
    assert inner.node_counts == {"Group": 1, "Transform": 1} and inner.def_names == {"G"}
    assert (inner.def_count, inner.use_count, inner.messages[1:]) == (1, 0, ())
    assert Counts.of(inner) == ours(vrmltools.parse(PINNED["use_inside_dropped.wrl"]), inner)


def test_unknown_fields_and_routes(pinned: dict[str, XiteSummary]) -> None:
    # X2: the value of an unknown field is dropped
    s = pinned["unknown_field.wrl"]
    assert s.node_counts == {"Shape": 1, "Box": 1}
    assert s.unknown_fields() == {("Shape", "apperance")}
    assert Counts.of(s) == ours(vrmltools.parse(PINNED["unknown_field.wrl"]), s)
    # X3: a ROUTE naming a field its node lacks is dropped; duplicate ROUTEs are one
    r = pinned["route_unknown_field.wrl"]
    assert r.ok and r.route_count == 0 and r.bad_routes() == 1
    twice = pinned["route_twice.wrl"]
    assert twice.route_count == 1
    assert Counts.of(twice) == ours(vrmltools.parse(PINNED["route_twice.wrl"]), twice)


def test_redefined_proto(pinned: dict[str, XiteSummary]) -> None:
    # X4: the earlier PROTO becomes P_1, and its instances with it; undone by the summary
    s = pinned["proto_twice.wrl"]
    assert s.proto_names == {"P"} and s.renamed == {"P_1": "P"}
    assert s.node_counts == {"P": 2, "Group": 1, "Transform": 1}


def test_route_before_its_def_fails_the_file(pinned: dict[str, XiteSummary]) -> None:
    # X3: tovrmlx3d drops such a ROUTE, we warn (V409); X_ITE stops
    s = pinned["route_before_def.wrl"]
    assert not s.ok and "Unknown named or imported node 'V'" in s.reason


def test_numbered_names_are_x_ites_own(pinned: dict[str, XiteSummary]) -> None:
    # X4: X_ITE writes no DEF for a name _N that nothing USEs, taking it for one of its own
    s = pinned["numbered_defs.wrl"]
    assert s.def_names == {"_1", "_7"}
    xml = Path(s.path + ".xite.x3d").read_text("utf-8")
    assert "DEF='_7'" in xml and "DEF='_1'" not in xml


def test_empty_urls(pinned: dict[str, XiteSummary]) -> None:
    # X8: EXTERNPROTO E [] [] is read; <ExternProtoDeclare url=''> too, with a warning
    assert pinned["empty_urls.wrl"].externproto_names == {"E"}
    assert pinned["empty_urls.wrl"].messages == ()
    xml = pinned["empty_url.x3d"]
    assert xml.externproto_names == {"E", "F"}
    assert any("Expected url attribute with value" in t for t in xml.texts)


def test_is_field_to_eventin_in_xml_only_warns(pinned: dict[str, XiteSummary]) -> None:
    # X7: the VRML parser refuses the file (test_headers_and_vrml97_leniency), the XML one
    # drops the connection with a warning
    s = pinned["is_field_to_eventin.x3d"]
    assert s.ok and s.node_counts == {"Group": 1, "P": 1}
    assert any("incompatible as an IS mapping" in t for t in s.texts)


def test_text_that_is_not_utf8(pinned: dict[str, XiteSummary]) -> None:
    # X6: X_ITE decodes UTF-8 with replacement characters; we fall back to Windows-1252 (V104)
    s = pinned["windows_1252.wrl"]
    assert s.def_names == {"M\ufffd"}
    scene = vrmltools.parse(PINNED_BYTES["windows_1252.wrl"].decode("cp1252"))
    assert ours(scene).def_names == {"M\u00f6"}


def test_headers_and_vrml97_leniency(pinned: dict[str, XiteSummary]) -> None:
    assert not pinned["vrml1.wrl"].ok
    assert "No suitable file handler" in pinned["vrml1.wrl"].reason
    assert pinned["no_header.wrl"].node_counts == {"Transform": 1, "Shape": 1, "Box": 1}
    bad_is = pinned["is_field_to_eventin.wrl"]
    assert not bad_is.ok and "incompatible as an IS mapping" in bad_is.reason
    lod = pinned["lod_level.wrl"]
    assert lod.node_counts == {"LOD": 1, "Group": 1, "WorldInfo": 1} and lod.def_names == {"W"}


# ---------------------------------------------------------------------------------------------
# the helper itself


FAKE = r"""
const fs = require("fs");
const emit = (o) => fs.writeSync(1, JSON.stringify({ xite: 1, ...o }) + "\n");
emit({ ready: true, seconds: 0.01 });
process.stdout.write("noise X_ITE might print\n");
for (const line of fs.readFileSync(0, "utf8").split("\n").filter(Boolean)) {
  const { path } = JSON.parse(line);
  if (require("path").basename(path).startsWith("crash")) process.exit(3);
  emit({ path, ok: true, node_counts: { Group: 1 }, def_names: [], def_count: 0, use_count: 0,
         route_count: 0, proto_names: [], externproto_names: [], externproto_urls: {} });
}
emit({ done: true });
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_a_crash_fails_one_file_and_the_rest_are_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import xite_oracle

    fake = tmp_path / "fake.js"
    fake.write_text(FAKE, encoding="utf-8")
    monkeypatch.setattr(xite_oracle, "XITE", shutil.which("node"))
    monkeypatch.setattr(xite_oracle, "SCRIPT", fake)
    monkeypatch.setattr(xite_oracle, "XITE_DIR", tmp_path)
    names = ["a.wrl", "crash.wrl", "b.wrl", "crash2.wrl"]
    run = xite_oracle.xite_summaries([tmp_path / n for n in names])
    got = {Path(p).name: s for p, s in run.summaries.items()}
    assert list(got) == names
    assert [got[n].ok for n in names] == [True, False, True, False]
    assert "exit 3" in (got["crash.wrl"].error or "")
    assert got["b.wrl"].node_counts == {"Group": 1}
    assert run.processes == 2  # the second crash is on the last file


def test_xite_missing_is_a_clean_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    import xite_oracle

    monkeypatch.setattr(xite_oracle, "XITE", None)
    with pytest.raises(XiteFailed):
        xite_oracle.xite_summaries(["x.wrl"])
    with pytest.raises(XiteFailed):
        xite_oracle.x3d_tidy([])
