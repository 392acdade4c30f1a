"""Differential-test oracle: what Castle Game Engine's ``tovrmlx3d`` reads from a VRML97/X3D file.

``tovrmlx3d --encoding=xml FILE`` (Debian package view3dscene 4.2.0, Castle Game Engine
7.0-alpha.2) reads a VRML 1.0 / VRML97 / X3D file and writes X3D XML to stdout.  This module runs
it and reduces the XML to a :class:`Summary` -- node counts per type, DEF names, ROUTE count,
PROTO names -- that can be compared with what our own parser reads from the same file.

The summary is made to follow the source text as written (USE stays USE, PROTO instances stay
instances, nothing expanded, nodes inside PROTO bodies and interface defaults counted).  Where
tovrmlx3d's output departs from the source in a way that can be undone here, it is undone:

* a USE of a PROTO instance is written by tovrmlx3d as a second full copy carrying the same
  ``DEF``; such a copy is counted as a USE (see :func:`summarize_x3d`);
* DEF names containing ``( ) : |`` are written as ``CastleEncoded_...`` with those characters
  (and then ``$`` too) as ``$<code>$`` escapes; they are decoded back;
* tovrmlx3d also reads every Inline and EXTERNPROTO file a world names; by default it is run on
  an isolated copy so that it reads exactly one file (see :func:`tovrmlx3d_summary`).

Differences that cannot be undone (ROUTEs tovrmlx3d drops, content of unknown nodes, VRML 1.0
passed through, files it stops reading half-way, ``LOD.level``) are described, with the
normalisation a differential test should apply, in ``tests/ORACLE_NOTES.md``.
"""

from __future__ import annotations

import gzip
import os
import re
import shutil
import subprocess
import tempfile
import time
import zlib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

TOVRMLX3D: str | None = shutil.which("tovrmlx3d")

#: X3D XML elements that are structure, not nodes; they are never counted as nodes.
STRUCTURAL: frozenset[str] = frozenset(
    {
        "X3D",
        "head",
        "meta",
        "Scene",
        "component",
        "unit",
        "ROUTE",
        "IMPORT",
        "EXPORT",
        "ProtoDeclare",
        "ProtoInterface",
        "ProtoBody",
        "field",
        "IS",
        "connect",
        "fieldValue",
        "ExternProtoDeclare",
        "ProtoInstance",  # counted under its ``name`` attribute instead
    }
)

#: Warning texts after which tovrmlx3d's output no longer describes the whole file.
PARTIAL_READ_MARKERS: tuple[str, ...] = ("will skip the rest of",)
#: Warning text of tovrmlx3d passing VRML 1.0 / Inventor nodes through unconverted.
VRML1_MARKER = "Converting VRML 1.0 or Inventor to X3D is not implemented"
#: Warning text printed once per ROUTE that tovrmlx3d could not resolve and did not write.
DROPPED_ROUTE_MARKER = "Cannot save VRML route"
#: stderr lines from the sound libraries (OpenAL/ALSA on a machine without a sound card).
_NOISE_PREFIXES: tuple[str, ...] = ("ALSA lib ", "AL lib: ")
#: stderr text of a failed open because another tovrmlx3d holds its lock on the same file.
_LOCK_BUSY = "Try again"
_WARNING_START = re.compile(r"^tovrmlx3d: ")
_CASTLE_ENCODED = "CastleEncoded_"
_CASTLE_ESCAPE = re.compile(r"\$(\d+)\$")
_MFSTRING_ITEM = re.compile(r'"((?:\\.|[^"\\])*)"')
#: URN prefixes by which tovrmlx3d resolves an EXTERNPROTO to a built-in node type.
BUILTIN_URN_PREFIXES: tuple[str, ...] = (
    "urn:web3d:vrml97:node:",
    "urn:web3d:x3d:node:",
    "urn:castle-engine.io:node:",
    "urn:vrmlengine.sourceforge.net:node:",
)
# A string, a comment, or the word ``level`` used as LOD's MFNode field (followed by ``[``, DEF,
# USE or a node type and ``{``); Castle's own Logger node has an SFInt32 ``level`` left alone.
_LOD_LEVEL = re.compile(
    r'"(?:\\.|[^"\\])*"|#[^\n\r]*'
    r"|(?<![^\s,\[\]{}])level(?=\s*(?:\[|DEF\s|USE\s|[^\s\d,\[\]{}#\"'][^\s,\[\]{}#\"']*\s*\{))"
)
_NODE_TYPE_BEFORE = re.compile(r"(?:MFNode|SFNode)\s+$")


class OracleFailed(Exception):
    """tovrmlx3d did not read the file: non-zero exit, crash, timeout or a partial read."""

    def __init__(
        self,
        message: str,
        *,
        returncode: int | None = None,
        warnings: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.message = message
        self.returncode = returncode
        self.warnings = warnings


@dataclass(frozen=True)
class Summary:
    """What tovrmlx3d read, reduced to counts that a differential test compares.

    Counting rules (kept identical everywhere in this module):

    * ``node_counts``: one per node occurrence, by VRML node type name.  A ``USE`` counts once
      under the type of the node it refers to (and has no children to count).  A PROTO instance
      counts once under its PROTO/EXTERNPROTO name; the nodes in its field values
      (``fieldValue``) are counted too, the expansion of its body is not.  Nodes inside PROTO
      bodies, inside PROTO interface defaults and inside Script ``field`` values are counted.
      X3D structure (:data:`STRUCTURAL`) is not counted.
    * ``def_names``: the set of all DEF names, including names inside PROTO bodies and inside
      interface defaults, with tovrmlx3d's ``CastleEncoded_`` escapes decoded.
    * ``def_count``: number of DEF occurrences (a duplicate DEF name counts each time).
    * ``use_count``: number of USE occurrences (including re-expanded PROTO-instance USEs).
    * ``route_count``: all ROUTEs written, including those inside PROTO bodies.
    * ``proto_names`` / ``externproto_names``: names of all PROTO / EXTERNPROTO declarations,
      nested ones included; ``externproto_urls`` maps each EXTERNPROTO name to its URL list.
    * ``dropped_routes``: ROUTEs tovrmlx3d read but did not write because it could not resolve
      them (one ``Cannot save VRML route`` warning each); ``route_count + dropped_routes`` is
      the number of ROUTE statements it read.
    * ``warnings``: tovrmlx3d's stderr warnings, one string per warning (continuation lines
      joined with ``\\n``), sound-library noise removed.
    * ``vrml1``: tovrmlx3d passed VRML 1.0 / Inventor nodes through unconverted; the counts are
      then of VRML 1.0 node types.
    * ``complete``: False when tovrmlx3d stopped reading half-way (only with ``allow_partial``).
    * ``seconds``: wall-clock time of the tovrmlx3d run (not compared).
    """

    node_counts: dict[str, int] = field(hash=False)
    def_names: frozenset[str]
    route_count: int
    proto_names: frozenset[str]
    externproto_names: frozenset[str] = frozenset()
    externproto_urls: dict[str, tuple[str, ...]] = field(default_factory=dict, hash=False)
    def_count: int = 0
    use_count: int = 0
    dropped_routes: int = 0
    warnings: tuple[str, ...] = ()
    vrml1: bool = False
    complete: bool = True
    seconds: float = field(default=0.0, compare=False)


def decode_castle_name(name: str) -> str:
    """Undo tovrmlx3d's ``CastleEncoded_`` DEF-name escape (``a:b`` is ``CastleEncoded_a$58$b``)."""
    if not name.startswith(_CASTLE_ENCODED):
        return name
    body = name[len(_CASTLE_ENCODED) :]
    return _CASTLE_ESCAPE.sub(lambda m: chr(int(m.group(1))), body)


def builtin_urn_type(url: str) -> str | None:
    """Node type named by a URN tovrmlx3d maps to a built-in node (``urn:web3d:vrml97:node:T``).

    tovrmlx3d takes the first URL of an EXTERNPROTO that it can load; when that is such a URN
    (and ``T`` is a node type it knows), instances are written as plain ``T`` nodes.
    """
    for prefix in BUILTIN_URN_PREFIXES:
        if url.startswith(prefix):
            return url[len(prefix) :] or None
    return None


def parse_mfstring(value: str) -> tuple[str, ...]:
    """Items of an X3D XML MFString attribute (``'"a" "b"'``), with ``\\"`` and ``\\\\`` undone."""
    return tuple(re.sub(r"\\(.)", r"\1", m.group(1)) for m in _MFSTRING_ITEM.finditer(value))


def parse_warnings(stderr: str) -> tuple[str, ...]:
    """Split tovrmlx3d's stderr into warnings; lines not starting a warning continue the last."""
    warnings: list[str] = []
    for line in stderr.splitlines():
        if not line.strip() or line.startswith(_NOISE_PREFIXES):
            continue
        if _WARNING_START.match(line) or not warnings:
            warnings.append(line)
        else:
            warnings[-1] += "\n" + line
    return tuple(warnings)


def _scope_of(element: etree._Element) -> etree._Element | None:
    """The nearest enclosing ProtoDeclare (a DEF/USE name scope), or None for the file scope."""
    for ancestor in element.iterancestors():
        if ancestor.tag == "ProtoDeclare":
            return ancestor
    return None


def _shape(element: etree._Element, *, root: bool = True) -> tuple[object, ...]:
    """Structure of an element ignoring whitespace and the root's ``containerField``.

    Below the root a DEF or USE node is reduced to its type and name: in tovrmlx3d's second copy
    of a PROTO instance the nodes DEF'd in the first copy are written as USE.
    """
    ref = element.get("DEF") or element.get("USE")
    if not root and ref is not None:
        return ("ref", element.tag, element.get("name"), ref)
    attrs = sorted(
        (k, v) for k, v in element.attrib.items() if not (root and k == "containerField")
    )
    children = tuple(_shape(c, root=False) for c in element if isinstance(c.tag, str))
    return (element.tag, tuple(attrs), children)


class _Counter:
    """One walk over the X3D tree applying the counting rules of :class:`Summary`."""

    def __init__(self) -> None:
        self.nodes: Counter[str] = Counter()
        self.defs: set[str] = set()
        self.def_count = 0
        self.use_count = 0
        self.routes = 0
        self.protos: set[str] = set()
        self.externprotos: set[str] = set()
        self.externproto_urls: dict[str, tuple[str, ...]] = {}
        # (scope, DEF name) -> (PROTO name, shape) of the first ProtoInstance with that DEF;
        # the scope element itself is the key (keeping its lxml proxy, hence its identity, alive)
        self.instances: dict[tuple[object, str], tuple[str, tuple[object, ...]]] = {}

    def walk(self, elements: Iterable[etree._Element]) -> None:
        for element in elements:
            if isinstance(element.tag, str):
                self.visit(element)

    def visit(self, element: etree._Element) -> None:
        tag = element.tag
        assert isinstance(tag, str)
        if tag == "ROUTE":
            self.routes += 1
        elif tag == "ProtoDeclare":
            self.protos.add(element.get("name", ""))
        elif tag == "ExternProtoDeclare":
            self.externprotos.add(element.get("name", ""))
            self.externproto_urls[element.get("name", "")] = parse_mfstring(element.get("url", ""))
        elif tag == "ProtoInstance":
            self.visit_instance(element)
            return
        elif tag not in STRUCTURAL:
            self.visit_node(tag, element)
            if element.get("USE") is not None:
                return
        self.walk(element)

    def visit_node(self, type_name: str, element: etree._Element) -> None:
        self.nodes[type_name] += 1
        if element.get("USE") is not None:
            self.use_count += 1
        def_name = element.get("DEF")
        if def_name is not None:
            self.def_count += 1
            self.defs.add(decode_castle_name(def_name))

    def visit_instance(self, element: etree._Element) -> None:
        use_name = element.get("USE")
        scope = _scope_of(element)
        if use_name is not None:
            # tovrmlx3d writes a USE of an instance without ``name`` (seen for EXTERNPROTOs
            # it could not load); take the name from the DEF.
            known = self.instances.get((scope, decode_castle_name(use_name)))
            self.nodes[element.get("name") or (known[0] if known else "ProtoInstance")] += 1
            self.use_count += 1
            return
        name = element.get("name", "")
        def_name = element.get("DEF")
        if def_name is not None:
            key = (scope, decode_castle_name(def_name))
            shape = _shape(element)
            first = self.instances.get(key)
            if first is not None and first == (name, shape):
                # a USE of a PROTO instance, re-expanded by tovrmlx3d as an identical DEF copy
                self.nodes[name] += 1
                self.use_count += 1
                return
            self.instances.setdefault(key, (name, shape))
            self.def_count += 1
            self.defs.add(key[1])
        self.nodes[name] += 1
        self.walk(element)

    def summary(self, warnings: tuple[str, ...], *, complete: bool, seconds: float) -> Summary:
        return Summary(
            node_counts=dict(self.nodes),
            def_names=frozenset(self.defs),
            route_count=self.routes,
            proto_names=frozenset(self.protos),
            externproto_names=frozenset(self.externprotos),
            externproto_urls=dict(self.externproto_urls),
            def_count=self.def_count,
            use_count=self.use_count,
            dropped_routes=sum(DROPPED_ROUTE_MARKER in w for w in warnings),
            warnings=warnings,
            vrml1=any(VRML1_MARKER in w for w in warnings),
            complete=complete,
            seconds=seconds,
        )


def _xml_parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, huge_tree=True, remove_pis=True
    )


def summarize_x3d(
    xml: bytes,
    warnings: tuple[str, ...] = (),
    *,
    complete: bool = True,
    seconds: float = 0.0,
) -> Summary:
    """Summarise X3D XML (as written by tovrmlx3d) by the rules of :class:`Summary`.

    A ``ProtoInstance`` carrying a DEF that an earlier ProtoInstance in the same scope already
    carries, with identical content, is taken as tovrmlx3d's expansion of a ``USE`` and counted
    as a USE.  (A source file with two textually identical ``DEF X P {...}`` instances is
    therefore summarised as DEF + USE; such a file is rare and already invalid-looking.)
    """
    try:
        root = etree.fromstring(xml, _xml_parser())
    except etree.XMLSyntaxError as exc:
        raise OracleFailed(f"tovrmlx3d wrote unparsable XML: {exc}", warnings=warnings) from exc
    scene = root.find("Scene")
    if root.tag != "X3D" or scene is None:
        raise OracleFailed("tovrmlx3d output has no <X3D><Scene>", warnings=warnings)
    counter = _Counter()
    counter.walk(scene)
    return counter.summary(warnings, complete=complete, seconds=seconds)


def run_tovrmlx3d(
    path: str | os.PathLike[str], timeout: float = 60, *, retries: int = 5
) -> tuple[bytes, tuple[str, ...], float]:
    """Run ``tovrmlx3d --encoding=xml path``; return (stdout, warnings, seconds).

    tovrmlx3d takes a non-blocking exclusive ``flock`` on every file it opens (the main file,
    Inlines, EXTERNPROTO files), so two runs touching the same file at once make one fail with
    ``Unable to open file ...: Try again``; that failure is retried.
    """
    if TOVRMLX3D is None:
        raise OracleFailed("tovrmlx3d is not installed")
    command = [TOVRMLX3D, "--encoding=xml", os.fspath(path)]
    for attempt in range(retries + 1):
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, timeout=timeout, check=False)
        except subprocess.TimeoutExpired as exc:
            raise OracleFailed(f"tovrmlx3d timed out after {timeout} s on {path}") from exc
        seconds = time.perf_counter() - start
        stderr = done.stderr.decode("utf-8", "replace")
        warnings = parse_warnings(stderr)
        if done.returncode == 0:
            return done.stdout, warnings, seconds
        if _LOCK_BUSY in stderr and attempt < retries:
            time.sleep(0.05 * 2**attempt)
            continue
        reason = f"signal {-done.returncode}" if done.returncode < 0 else f"exit {done.returncode}"
        detail = stderr.strip().splitlines()
        raise OracleFailed(
            f"tovrmlx3d failed ({reason}) on {path}: {' | '.join(detail)[:500]}",
            returncode=done.returncode,
            warnings=warnings,
        )
    raise AssertionError("unreachable")  # pragma: no cover


def rewrite_lod_level(text: str) -> str:
    """Rename VRML97 ``LOD { level [...] }`` to X3D ``LOD { children [...] }``.

    tovrmlx3d 4.2.0 rejects the VRML97 field name ``level`` and skips the rest of the file; the
    X3D name it accepts.  Strings, comments, ``level`` not followed by nodes (Castle's
    ``Logger { level 3 }``) and PROTO field declarations ``MFNode level`` are left alone.
    """

    def replace(match: re.Match[str]) -> str:
        word = match.group(0)
        if word != "level" or _NODE_TYPE_BEFORE.search(text, 0, match.start()):
            return word
        return "children"

    return _LOD_LEVEL.sub(replace, text)


def _read_source(path: str | os.PathLike[str]) -> str:
    data = Path(path).read_bytes()
    if data[:2] == b"\x1f\x8b":
        data = gzip.decompress(data)
    return data.decode("utf-8", "surrogateescape")


def partial_read_warnings(warnings: Iterable[str]) -> Iterator[str]:
    """The warnings saying tovrmlx3d stopped reading the file half-way."""
    return (w for w in warnings if any(m in w for m in PARTIAL_READ_MARKERS))


def tovrmlx3d_summary(
    path: str | os.PathLike[str],
    timeout: float = 60,
    *,
    isolate: bool = True,
    fix_lod_level: bool = False,
    allow_partial: bool = False,
) -> Summary:
    """Run tovrmlx3d on ``path`` and summarise what it read (see :class:`Summary`).

    ``isolate`` (default): tovrmlx3d reads a copy of the file alone in a temporary directory, so
    that it reads exactly one file, as our parser does.  Otherwise it also loads every Inline
    and EXTERNPROTO file the world refers to, and their parse errors are printed exactly like
    the main file's (so a partial read cannot be told apart), one of them can crash it, and
    concurrent runs on files sharing a dependency contend for its file locks.  Isolated,
    relative EXTERNPROTO URLs do not resolve; the summary is unaffected except that ROUTEs to
    fields the real PROTO lacks are not dropped (see ``tests/ORACLE_NOTES.md``).

    ``fix_lod_level``: a file using VRML97 ``LOD.level`` (which tovrmlx3d 4.2.0 cannot read) is
    read as rewritten by :func:`rewrite_lod_level` (always from a temporary copy).

    Raises :class:`OracleFailed` when tovrmlx3d exits non-zero (unreadable header, internal
    error, crash), times out, writes no usable XML, or -- unless ``allow_partial`` -- reports
    that it skipped the rest of a file after a parse error (it then exits 0 with only the
    top-level statements read before the error; ``Summary.complete`` is False).
    """
    source = Path(path)
    data: bytes | None = None
    name = source.name
    if fix_lod_level:
        try:
            text = _read_source(source)
        except (OSError, EOFError, zlib.error):  # corrupt gzip: let tovrmlx3d report it
            text = ""
        fixed = rewrite_lod_level(text)
        if fixed != text:
            data = fixed.encode("utf-8", "surrogateescape")
            name = name.removesuffix(".gz")
    if data is None and not isolate:
        return _summary_of(source, source, timeout, allow_partial)
    with tempfile.TemporaryDirectory(prefix="oracle-") as tmp:
        copy = Path(tmp) / name
        copy.write_bytes(source.read_bytes() if data is None else data)
        return _summary_of(copy, source, timeout, allow_partial)


def _summary_of(run: Path, label: Path, timeout: float, allow_partial: bool) -> Summary:
    try:
        xml, warnings, seconds = run_tovrmlx3d(run, timeout)
    except OracleFailed as exc:
        raise OracleFailed(
            exc.message.replace(str(run), str(label)),
            returncode=exc.returncode,
            warnings=exc.warnings,
        ) from exc
    partial = list(partial_read_warnings(warnings))
    if partial and not allow_partial:
        raise OracleFailed(
            f"tovrmlx3d read only part of {label}: {partial[0]}", returncode=0, warnings=warnings
        )
    return summarize_x3d(xml, warnings, complete=not partial, seconds=seconds)
