"""Differential-test oracle: what X_ITE (the X3D/VRML browser in JavaScript) reads from a file.

``tests/xite/`` is a small npm project: X_ITE 15.0.1 through x_ite-node (X_ITE under Node.js)
and x3d-tidy (the X3D converter by X_ITE's author), with a stand-in for skia-canvas, whose install
script fetches a native binary from GitHub, and ``summarize.js``, which reads many files in one
``node`` process and prints a JSON summary per file (node counts per type, DEF names, ROUTE
count, PROTO/EXTERNPROTO names, what X_ITE printed) by the counting rules of
:class:`oracle.Summary`. ``.ci/run`` installs it (``npm ci --prefix tests/xite``).

Everything here is None or raises :class:`XiteFailed` cleanly when ``node`` or that install is
absent: tests skip with :data:`XITE_MISSING`. How X_ITE departs from the VRML97 text as written,
and how the tests normalise each case: ``tests/ORACLE_NOTES.md``, "X_ITE as an oracle".
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import subprocess
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

XITE_DIR = Path(__file__).resolve().parent / "xite"
SCRIPT = XITE_DIR / "summarize.js"
_MODULES = XITE_DIR / "node_modules"
_NEEDED = ("x_ite", "x_ite-node", "x3d-tidy", "skia-canvas", "jsdom")


def _missing() -> str | None:
    if shutil.which("node") is None:
        return "node is not installed"
    absent = [name for name in _NEEDED if not (_MODULES / name / "package.json").exists()]
    if absent:
        return f"tests/xite is not installed (npm ci --prefix tests/xite): {', '.join(absent)}"
    return None


#: Why the X_ITE oracle cannot run here, or None when it can.
XITE_MISSING: str | None = _missing()
#: The ``node`` executable when the oracle can run, else None.
XITE: str | None = shutil.which("node") if XITE_MISSING is None else None
#: x3d-tidy's command-line script, when installed.
X3D_TIDY: Path | None = (
    _MODULES / "x3d-tidy" / "bin" / "x3d-tidy.js" if XITE_MISSING is None else None
)

#: X_ITE's warning for a node type it does not know (VRML 2.0 files get only VRML97's nodes):
#: the node, its content and its DEF name are dropped.
UNKNOWN_NODE = re.compile(r"Unknown node type or proto '([^']+)'")
#: X_ITE's warning for a field its node lacks: the value (and the nodes in it) is dropped.
UNKNOWN_FIELD = re.compile(r"Unknown field '([^']+)' in (?:node )?class '?([^'\s]+?)'?\.?$", re.M)
#: X_ITE's warning for a ROUTE naming a field its node lacks, or mismatched types: dropped.
BAD_ROUTE = re.compile(r"Bad ROUTE specification")
#: X_ITE's warning for a USE of a name it does not know (its DEF was dropped): the USE is.
UNKNOWN_USE = re.compile(r"Named or imported node '([^']+)' not found")


class XiteFailed(Exception):
    """The X_ITE oracle could not run: node or the install missing, a crash, a timeout."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


@dataclass(frozen=True)
class Message:
    level: str  # log, info, warn, error, debug, trace (the console method X_ITE called)
    text: str


@dataclass(frozen=True)
class XiteSummary:
    """What X_ITE read from one file (``ok``), or why it could not (``error``).

    Counting rules as :class:`oracle.Summary`'s (see ``summarize.js``); DEF, PROTO and
    EXTERNPROTO names are those the file wrote (X_ITE's renamings are in ``renamed``).
    """

    path: str
    ok: bool
    error: str | None = None
    encoding: str | None = None  # VRML, XML, JSON ... (X_ITE's parser)
    version: str | None = None  # the specification version X_ITE took: 2.0 for VRML97
    node_counts: dict[str, int] = field(default_factory=dict)
    def_names: frozenset[str] = frozenset()
    def_count: int = 0
    use_count: int = 0
    route_count: int = 0
    proto_names: frozenset[str] = frozenset()
    externproto_names: frozenset[str] = frozenset()
    externproto_urls: dict[str, tuple[str, ...]] = field(default_factory=dict)
    renamed: dict[str, str | None] = field(default_factory=dict)
    messages: tuple[Message, ...] = ()
    seconds: float = 0.0

    @property
    def texts(self) -> tuple[str, ...]:
        return tuple(m.text for m in self.messages)

    @property
    def reason(self) -> str:
        """The gist of ``error``: X_ITE's parser errors come framed in lines of asterisks."""
        lines = [ln.strip() for ln in (self.error or "").splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("***")]
        where = next((ln for ln in lines if ln.startswith("Parser error at")), "")
        return f"{where}: {lines[-1]}" if where and lines[-1] != where else " ".join(lines[-1:])

    def unknown_node_types(self) -> set[str]:
        return {m.group(1) for t in self.texts for m in UNKNOWN_NODE.finditer(t)}

    def unknown_fields(self) -> set[tuple[str, str]]:
        """(node type, field) pairs X_ITE did not know, their values dropped."""
        texts = [t for t in self.texts if not BAD_ROUTE.search(t)]
        return {(m.group(2), m.group(1)) for t in texts for m in UNKNOWN_FIELD.finditer(t)}

    def bad_routes(self) -> int:
        return sum(bool(BAD_ROUTE.search(t)) for t in self.texts)

    def unknown_uses(self) -> set[str]:
        return {m.group(1) for t in self.texts for m in UNKNOWN_USE.finditer(t)}

    def dropped_anything(self) -> bool:
        """Whether X_ITE reported leaving out part of what the file wrote."""
        return bool(
            self.unknown_node_types()
            or self.unknown_fields()
            or self.bad_routes()
            or self.unknown_uses()
        )


def summary_from_json(data: dict[str, Any]) -> XiteSummary:
    messages = tuple(Message(str(m["level"]), str(m["text"])) for m in data.get("messages", ()))
    if not data.get("ok"):
        return XiteSummary(
            str(data["path"]),
            False,
            str(data.get("error") or "X_ITE failed"),
            messages=messages,
            seconds=float(data.get("seconds", 0.0)),
        )
    return XiteSummary(
        path=str(data["path"]),
        ok=True,
        encoding=data.get("encoding"),
        version=data.get("version"),
        node_counts={str(k): int(v) for k, v in data["node_counts"].items()},
        def_names=frozenset(data["def_names"]),
        def_count=int(data["def_count"]),
        use_count=int(data["use_count"]),
        route_count=int(data["route_count"]),
        proto_names=frozenset(data["proto_names"]),
        externproto_names=frozenset(data["externproto_names"]),
        externproto_urls={k: tuple(v) for k, v in data["externproto_urls"].items()},
        renamed=dict(data.get("renamed", {})),
        messages=messages,
        seconds=float(data.get("seconds", 0.0)),
    )


@dataclass(frozen=True)
class Job:
    """One file for X_ITE to read; with ``x3d``, X_ITE also writes its X3D XML of it there."""

    path: Path
    x3d: Path | None = None

    def line(self) -> str:
        """The job for summarize.js, which runs in tests/xite: absolute paths."""
        item = {"path": os.path.abspath(self.path)}
        if self.x3d is not None:
            item["x3d"] = os.path.abspath(self.x3d)
        return json.dumps(item)


@dataclass
class Run:
    """The summaries of one run, keyed by the path as given, and what the run cost."""

    summaries: dict[str, XiteSummary]
    seconds: float  # wall time of the whole run
    startup: float  # node + X_ITE start-up, per process
    processes: int  # 1 unless a crash made it start again


def xite_summaries(
    items: Iterable[str | os.PathLike[str] | Job],
    *,
    timeout: float = 60.0,
    grace: float = 60.0,
) -> Run:
    """Have X_ITE read every file in one ``node`` process and summarise each.

    ``timeout`` bounds each file (summarize.js gives up on it and goes on); past ``timeout +
    grace`` without a word the process is killed. A file during which the process dies or is
    killed gets a failed summary, and a new process reads the files after it. Raises
    :class:`XiteFailed` when the oracle is not installed or cannot start.
    """
    if XITE is None:
        raise XiteFailed(XITE_MISSING or "X_ITE is not installed")
    given = (i if isinstance(i, Job) else Job(Path(i)) for i in items)
    jobs = list({os.path.abspath(j.path): j for j in given}.values())  # each file once
    start = time.perf_counter()
    summaries: dict[str, XiteSummary] = {}
    startup = 0.0
    processes = 0
    rest = jobs
    while rest:
        processes += 1
        done, ready = _one_process(rest, timeout, grace)
        startup = max(startup, ready)
        summaries.update(done)
        if len(done) >= len(rest) or not done:
            break
        rest = rest[len(done) :]
    as_given = {os.path.abspath(j.path): os.fspath(j.path) for j in jobs}
    summaries = {as_given.get(p, p): s for p, s in summaries.items()}
    return Run(summaries, time.perf_counter() - start, startup, processes)


def _one_process(
    jobs: Sequence[Job], timeout: float, grace: float
) -> tuple[dict[str, XiteSummary], float]:
    """Run summarize.js over ``jobs`` until it finishes or dies; the summaries it gave (the
    file it died on included, as failed) and its start-up time."""
    assert XITE is not None
    command = [XITE, os.fspath(SCRIPT), "--timeout", repr(timeout), "--jobs"]
    process = subprocess.Popen(
        command,
        cwd=XITE_DIR,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        encoding="utf-8",
        errors="replace",
    )
    lines: queue.Queue[str | None] = queue.Queue()
    stderr: list[str] = []
    feeder = threading.Thread(target=_feed, args=(process, jobs), daemon=True)
    reader = threading.Thread(target=_read, args=(process.stdout, lines), daemon=True)
    drain = threading.Thread(target=_drain, args=(process.stderr, stderr), daemon=True)
    for thread in (feeder, reader, drain):
        thread.start()
    done: dict[str, XiteSummary] = {}
    ready = 0.0
    finished = False
    try:
        while len(done) < len(jobs):
            wait = timeout + grace + (120.0 if not ready else 0.0)  # a cold start is slow
            try:
                line = lines.get(timeout=wait)
            except queue.Empty:
                _failed(done, jobs, f"X_ITE gave no answer for {wait:.0f} s (killed)")
                break
            if line is None:  # the process ended
                break
            data = _parse(line)
            if data is None:
                continue
            if data.get("ready"):
                ready = float(data.get("seconds", 0.0))
            elif data.get("done"):
                finished = True
                break
            elif "path" in data:
                done[str(data["path"])] = summary_from_json(data)
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()
        drain.join(timeout=5)
    if len(done) < len(jobs) and not finished:
        code = process.returncode
        detail = " | ".join("".join(stderr).strip().splitlines()[-3:])[:500]
        reason = f"signal {-code}" if code < 0 else f"exit {code}"
        if not ready:
            raise XiteFailed(f"summarize.js did not start ({reason}): {detail}")
        _failed(done, jobs, f"X_ITE's process ended ({reason}): {detail}")
    return done, ready


def _failed(done: dict[str, XiteSummary], jobs: Sequence[Job], message: str) -> None:
    """The first file without a summary fails with ``message``."""
    for job in jobs:
        path = os.path.abspath(job.path)
        if path not in done:
            done[path] = XiteSummary(path, False, message)
            return


def _feed(process: subprocess.Popen[str], jobs: Sequence[Job]) -> None:
    assert process.stdin is not None
    try:
        process.stdin.write("".join(job.line() + "\n" for job in jobs))
        process.stdin.close()
    except (BrokenPipeError, OSError):
        pass


def _read(stream: Any, lines: queue.Queue[str | None]) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _drain(stream: Any, into: list[str]) -> None:
    for line in stream:
        if len(into) < 200:
            into.append(line)


def _parse(line: str) -> dict[str, Any] | None:
    try:
        data = json.loads(line)
    except json.JSONDecodeError:
        return None
    return data if isinstance(data, dict) and data.get("xite") == 1 else None


def xite_summary(path: str | os.PathLike[str], timeout: float = 60.0) -> XiteSummary:
    """One file (a node process of its own: prefer :func:`xite_summaries` for many)."""
    return next(iter(xite_summaries([path], timeout=timeout).summaries.values()))


def x3d_tidy(pairs: Iterable[tuple[Path, Path]], timeout: float = 300.0) -> float:
    """Convert each input to its output with the x3d-tidy command line (the output's suffix
    picks the encoding: .x3d, .x3dv, .x3dj ...), all in one process; returns the seconds taken.
    Raises :class:`XiteFailed` if it fails."""
    if XITE is None or X3D_TIDY is None:
        raise XiteFailed(XITE_MISSING or "x3d-tidy is not installed")
    pairs = list(pairs)
    inputs = [os.fspath(a) for a, _ in pairs]
    outputs = [os.fspath(b) for _, b in pairs]
    command = [XITE, "--require", "./polyfill.js", os.fspath(X3D_TIDY), "-i", *inputs]
    command += ["-o", *outputs]
    start = time.perf_counter()
    try:
        done = subprocess.run(
            command, cwd=XITE_DIR, capture_output=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired as exc:
        raise XiteFailed(f"x3d-tidy timed out after {timeout} s") from exc
    if done.returncode != 0:
        detail = done.stderr.decode("utf-8", "replace").strip()[-500:]
        raise XiteFailed(f"x3d-tidy failed (exit {done.returncode}): {detail}")
    return time.perf_counter() - start
