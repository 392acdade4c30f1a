"""Speed and memory benchmark of the vrmltools reader/writer against ``tovrmlx3d``.

One command measures, in the same run and each in a fresh subprocess, wall time and peak RSS of

* ``tovrmlx3d FILE > /dev/null``                         (reference: read + rewrite),
* ``python -m vrmltools fmt FILE -o OUT --force``          (read + write),
* ``python -c "import vrmltools,sys; vrmltools.load(sys.argv[1])" FILE``   (parse only),
* ``python -c "import vrmltools"``                         (interpreter + import baseline),

on generated worlds (``bench/gen_worlds.py``) and the largest VRML97 files of ``../shared/corpus``,
then prints one table with PASS/FAIL marks per target and a linearity line. See bench/README.md.

    python bench/run.py [--sizes 5 20 50] [--corpus-largest N] [--repeat R] [--json OUT]
                        [--python EXE] [--cmd NAME=TEMPLATE ...]
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import itertools
import json
import os
import platform
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
WORLDS = BENCH / "worlds"
CORPUS = ROOT / ".." / "shared" / "corpus"
MB = 1_000_000

TARGET_RATIO = 0.5  # fmt time / tovrmlx3d time, at most
TARGET_PARSE_MBS = 25.0  # net parse throughput, at least
TARGET_RSS_RATIO = 4.0  # fmt peak RSS / file size, at most
LINEAR_TOL = 1.25  # per-MB cost at the largest world / at the smallest, at most
# stderr text of a run that exited 0 but gave up reading (tovrmlx3d skips the rest of a file it
# cannot parse and still exits 0); such a time is no reference
PARTIAL_MARKERS = ("will skip the rest",)

DEFAULT_TEMPLATES: dict[str, str] = {
    "ref": "tovrmlx3d {in}",
    "fmt": "{python} -m vrmltools fmt {in} -o {out} --force",
    "parse": '{python} -c "import vrmltools,sys; vrmltools.load(sys.argv[1])" {in}',
    "baseline": '{python} -c "import vrmltools"',
}


@dataclass
class Measurement:
    """Best wall time and peak RSS of one command over its repeats, or why it failed."""

    wall_s: float | None = None
    maxrss_kib: int | None = None
    error: str | None = None
    partial: str | None = None  # exit 0, but stderr says the input was not read to the end

    @property
    def ok(self) -> bool:
        return self.error is None and self.wall_s is not None


@dataclass
class FileResult:
    """All measurements for one input file."""

    name: str
    path: str
    size_bytes: int
    kind: str  # "world" or "corpus"
    runs: dict[str, Measurement] = field(default_factory=dict)

    @property
    def size_mb(self) -> float:
        return self.size_bytes / MB


# ----------------------------------------------------------------------------- running commands


def first_error_line(stderr: str, rc: int) -> str:
    """What went wrong: stderr's first line, or for a Python traceback its exception line."""
    raw = [ln for ln in stderr.splitlines() if ln.strip()]
    if not raw:
        return f"exit status {rc}"
    line = raw[0]
    if line.startswith("Traceback"):
        frames = [i for i, ln in enumerate(raw) if ln.startswith("  File ")]
        after = raw[frames[-1] + 1 :] if frames else raw[1:]
        line = next((ln for ln in after if not ln[0].isspace()), raw[-1])
    return line.strip()[:200]


def run_once(argv: Sequence[str], env: Mapping[str, str], cwd: Path, timeout: float) -> Measurement:
    """Run ``argv`` once with stdout to /dev/null; wall time and the child's ru_maxrss (KiB)."""
    with tempfile.TemporaryFile() as err, open(os.devnull, "wb") as devnull:
        start = time.perf_counter()
        try:
            proc = subprocess.Popen(
                list(argv),
                stdout=devnull,
                stderr=err,
                stdin=subprocess.DEVNULL,
                cwd=cwd,
                env=dict(env),
                start_new_session=True,
            )
        except OSError as exc:
            return Measurement(error=f"cannot start {argv[0]}: {exc.strerror}")
        timer = threading.Timer(timeout, _kill_group, (proc.pid,))
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)  # keep Popen from waiting again
        err.seek(0)
        stderr = err.read().decode("utf-8", "replace")
    if proc.returncode != 0:
        if proc.returncode == -signal.SIGKILL and wall >= timeout:
            return Measurement(error=f"timed out after {timeout:g} s")
        return Measurement(error=first_error_line(stderr, proc.returncode))
    partial = next(
        (ln for ln in stderr.splitlines() if any(k in ln for k in PARTIAL_MARKERS)), None
    )
    return Measurement(wall_s=wall, maxrss_kib=int(usage.ru_maxrss), partial=partial)


def _kill_group(pid: int) -> None:
    """Kill a timed-out child's process group (the child was started in its own session)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pid, signal.SIGKILL)


def best_of(
    argv: Sequence[str], repeat: int, env: Mapping[str, str], cwd: Path, timeout: float
) -> Measurement:
    """Minimum wall time and maximum peak RSS over ``repeat`` runs; the first failure wins."""
    best = Measurement()
    for _ in range(max(1, repeat)):
        m = run_once(argv, env, cwd, timeout)
        if not m.ok:
            return m
        assert m.wall_s is not None and m.maxrss_kib is not None
        best.wall_s = m.wall_s if best.wall_s is None else min(best.wall_s, m.wall_s)
        best.maxrss_kib = max(best.maxrss_kib or 0, m.maxrss_kib)
        best.partial = best.partial or m.partial
    return best


def expand(template: str, python: str, infile: Path | None, outfile: Path | None) -> list[str]:
    """Split a command template and fill in {python}, {in} and {out}."""
    values = {"python": python, "in": str(infile or ""), "out": str(outfile or "")}
    return [_fill(arg, values) for arg in shlex.split(template)]


def _fill(arg: str, values: Mapping[str, str]) -> str:
    for key, value in values.items():
        arg = arg.replace("{" + key + "}", value)
    return arg


def child_env() -> dict[str, str]:
    """Environment for the children: the project root first on PYTHONPATH (not installed yet)."""
    env = dict(os.environ)
    parts = [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(parts)
    return env


# ----------------------------------------------------------------------------- inputs


def ensure_worlds(sizes: Sequence[float]) -> list[Path]:
    """Generate the missing worlds (in a subprocess, to keep this process's RSS small)."""
    names = [WORLDS / f"world_{s:g}mb.wrl" for s in sizes]
    missing = [s for s, p in zip(sizes, names, strict=True) if not p.exists()]
    if missing:
        print(f"generating worlds {', '.join(f'{s:g}' for s in missing)} MB ...", file=sys.stderr)
        args = [sys.executable, str(BENCH / "gen_worlds.py"), "-o", str(WORLDS), "--size-mb"]
        subprocess.run(args + [f"{s:g}" for s in missing], check=True, stdout=subprocess.DEVNULL)
    return names


def vrml97_header(path: Path) -> bool:
    """True if the file (gzip-compressed or not) starts with a ``#VRML V2.0`` header."""
    try:
        with path.open("rb") as raw:
            magic = raw.read(2)
        opener = gzip.open if magic == b"\x1f\x8b" else open
        with opener(path, "rb") as fh:
            return fh.read(10) == b"#VRML V2.0"
    except (OSError, EOFError):
        return False


def data_size(path: Path) -> int:
    """Bytes of VRML text: the file size, or the decompressed size of a gzip file."""
    with path.open("rb") as raw:
        if raw.read(2) != b"\x1f\x8b":
            return path.stat().st_size
    total = 0
    with gzip.open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            total += len(chunk)
    return total


def largest_corpus_files(corpus: Path, n: int) -> list[Path]:
    """The ``n`` largest VRML97 files of the corpus (``broken/`` excluded)."""
    if n <= 0 or not corpus.is_dir():
        return []
    candidates: list[tuple[int, Path]] = []
    for path in corpus.rglob("*"):
        rel = path.relative_to(corpus)
        if rel.parts[0] == "broken" or not path.is_file():
            continue
        if path.name.lower().endswith((".wrl", ".wrz", ".wrl.gz")) and vrml97_header(path):
            candidates.append((path.stat().st_size, path))
    candidates.sort(key=lambda item: (-item[0], str(item[1])))
    return [p for _, p in candidates[:n]]


# ----------------------------------------------------------------------------- measuring


@dataclass
class Config:
    """Everything the measuring needs."""

    python: str
    templates: dict[str, str]
    repeat: int
    timeout: float
    have_ref: bool
    env: dict[str, str]


def measure_file(path: Path, kind: str, name: str, cfg: Config, tmp: Path) -> FileResult:
    """Measure tovrmlx3d, fmt and parse on one file."""
    result = FileResult(name=name, path=str(path), size_bytes=data_size(path), kind=kind)
    out = tmp / ("out_" + path.name)
    jobs = ["ref", "fmt", "parse"] if cfg.have_ref else ["fmt", "parse"]
    for job in jobs:
        argv = expand(cfg.templates[job], cfg.python, path, out)
        print(f"  {name}: {job} ...", file=sys.stderr, flush=True)
        result.runs[job] = best_of(argv, cfg.repeat, cfg.env, ROOT, cfg.timeout)
        out.unlink(missing_ok=True)
    return result


def measure_baseline(cfg: Config) -> Measurement:
    """Interpreter + ``import vrmltools``, best of at least 5 runs."""
    argv = expand(cfg.templates["baseline"], cfg.python, None, None)
    return best_of(argv, max(5, cfg.repeat), cfg.env, ROOT, cfg.timeout)


# ----------------------------------------------------------------------------- derived numbers


@dataclass
class Row:
    """The derived numbers of one table row (None where not measurable)."""

    ref_s: float | None
    fmt_s: float | None
    ratio: float | None
    parse_s: float | None
    parse_raw_mbs: float | None
    parse_net_mbs: float | None
    fmt_rss_ratio: float | None
    fmt_net_rss_ratio: float | None  # (fmt peak RSS - baseline peak RSS) / file size
    ref_rss_ratio: float | None
    ref_mbs: float | None


def rss_ratio(
    m: Measurement | None, size_bytes: int, minus: Measurement | None = None
) -> float | None:
    """Peak RSS (less ``minus``'s peak RSS, if given) divided by the file size."""
    if m is None or not m.ok or m.maxrss_kib is None:
        return None
    if minus is not None and (not minus.ok or minus.maxrss_kib is None):
        return None
    base = minus.maxrss_kib if minus is not None and minus.maxrss_kib is not None else 0
    return (m.maxrss_kib - base) * 1024 / size_bytes


def wall(m: Measurement | None) -> float | None:
    """The time of a complete, successful run."""
    return m.wall_s if m is not None and m.ok and not m.partial else None


def derive(r: FileResult, baseline: Measurement) -> Row:
    """Ratios and throughputs of one file."""
    ref_s, fmt_s, parse_s = (
        wall(r.runs.get("ref")),
        wall(r.runs.get("fmt")),
        wall(r.runs.get("parse")),
    )
    ratio = fmt_s / ref_s if fmt_s is not None and ref_s else None
    raw = r.size_mb / parse_s if parse_s else None
    net = None
    if parse_s is not None and baseline.ok and baseline.wall_s is not None:
        net_s = parse_s - baseline.wall_s
        net = r.size_mb / net_s if net_s > 0 else None
    return Row(
        ref_s=ref_s,
        fmt_s=fmt_s,
        ratio=ratio,
        parse_s=parse_s,
        parse_raw_mbs=raw,
        parse_net_mbs=net,
        fmt_rss_ratio=rss_ratio(r.runs.get("fmt"), r.size_bytes),
        fmt_net_rss_ratio=rss_ratio(r.runs.get("fmt"), r.size_bytes, baseline),
        ref_rss_ratio=rss_ratio(r.runs.get("ref"), r.size_bytes),
        ref_mbs=r.size_mb / ref_s if ref_s else None,
    )


def mark(value: float | None, limit: float, at_most: bool) -> str:
    """PASS / FAIL against a target, '-' when there is no value."""
    if value is None:
        return "-"
    good = value <= limit if at_most else value >= limit
    return "PASS" if good else "FAIL"


def cell(value: float | None, digits: int = 2, verdict: str = "") -> str:
    """A table cell: the number, then its mark."""
    text = "n/a" if value is None else f"{value:.{digits}f}"
    return f"{text} {verdict}".rstrip() if verdict and verdict != "-" else text


# ----------------------------------------------------------------------------- output

COLUMNS = (
    ("file", 26),
    ("MB", 6),
    ("tovrmlx3d s", 11),
    ("tov MB/s", 8),
    ("fmt s", 8),
    ("fmt/tov<=0.5", 12),
    ("parse s", 8),
    ("raw MB/s", 8),
    ("net MB/s>=25", 12),
    ("fmtRSS/size<=4", 14),
    ("net", 6),
    ("tovRSS/size", 11),
)


def table_lines(results: Sequence[FileResult], baseline: Measurement, have_ref: bool) -> list[str]:
    """The result table, one line per file, then the errors."""
    head = "  ".join(f"{name:>{w}}" if i else f"{name:<{w}}" for i, (name, w) in enumerate(COLUMNS))
    lines = [head, "-" * len(head)]
    problems: dict[tuple[str, str], list[str]] = {}
    for r in results:
        row = derive(r, baseline)
        cells = [
            r.name,
            f"{r.size_mb:.2f}",
            _run_cell(r, "ref", row.ref_s) if have_ref else "absent",
            cell(row.ref_mbs, 1),
            _run_cell(r, "fmt", row.fmt_s),
            cell(row.ratio, 2, mark(row.ratio, TARGET_RATIO, True)),
            _run_cell(r, "parse", row.parse_s),
            cell(row.parse_raw_mbs, 1),
            cell(row.parse_net_mbs, 1, mark(row.parse_net_mbs, TARGET_PARSE_MBS, False)),
            cell(row.fmt_rss_ratio, 2, mark(row.fmt_rss_ratio, TARGET_RSS_RATIO, True)),
            cell(row.fmt_net_rss_ratio, 2),
            cell(row.ref_rss_ratio, 2),
        ]
        lines.append(
            "  ".join(
                f"{c:>{w}}" if i else f"{c:<{w}}"
                for i, (c, (_, w)) in enumerate(zip(cells, COLUMNS, strict=True))
            )
        )
        for job, m in r.runs.items():
            if m.error or m.partial:
                text = f"ERR {m.error}" if m.error else f"stopped reading early: {m.partial}"
                problems.setdefault((job, text), []).append(r.name)
    if problems:
        lines.append("problems (ERR: stderr's first line, or a traceback's last):")
        for (job, text), names in problems.items():
            where = "all files" if len(names) == len(results) > 1 else ", ".join(names)
            lines.append(f"  {job} on {where}: {text}")
    return lines


def _run_cell(r: FileResult, job: str, value: float | None) -> str:
    m = r.runs.get(job)
    if m is None:
        return "-"
    if m.error:
        return "ERR"
    return f"{m.wall_s:.2f} !" if m.partial else cell(value)


def per_mb(
    r: FileResult, job: str, baseline: Measurement | None = None
) -> tuple[float, float] | None:
    """(seconds per MB, RSS MB per file MB) of one job; seconds net of ``baseline`` if given."""
    m = r.runs.get(job)
    if m is None or not m.ok or m.partial or m.wall_s is None or m.maxrss_kib is None:
        return None
    seconds = m.wall_s
    if baseline is not None:
        if not baseline.ok or baseline.wall_s is None:
            return None
        seconds -= baseline.wall_s
    return seconds / r.size_mb, m.maxrss_kib * 1024 / r.size_bytes


def linearity(results: Sequence[FileResult], baseline: Measurement) -> list[str]:
    """Time and RSS per MB on the smallest vs the largest generated world."""
    worlds = sorted((r for r in results if r.kind == "world"), key=lambda r: r.size_bytes)
    if len(worlds) < 2:
        return ["linearity: needs at least two generated worlds"]
    small, big = worlds[0], worlds[-1]
    lines = [f"linearity {small.name} -> {big.name} (per MB; large/small <= {LINEAR_TOL:g}):"]
    for job, base in (("ref", None), ("fmt", None), ("parse", baseline)):
        a, b = per_mb(small, job, base), per_mb(big, job, base)
        label = {"ref": "tovrmlx3d", "fmt": "fmt", "parse": "parse net"}[job]
        if a is None or b is None or a[0] <= 0:
            lines.append(f"  {label:<10} n/a")
            continue
        t_ratio, m_ratio = b[0] / a[0], b[1] / a[1]
        lines.append(
            f"  {label:<10} time {a[0]:.3f} -> {b[0]:.3f} s/MB (x{t_ratio:.2f} "
            f"{mark(t_ratio, LINEAR_TOL, True)})   RSS {a[1]:.2f} -> {b[1]:.2f} MB/MB "
            f"(x{m_ratio:.2f} {mark(m_ratio, LINEAR_TOL, True)})"
        )
        if len(worlds) >= 3:
            lines.append(f"  {'':<10} {marginal(worlds, job)}")
    return lines


def marginal(worlds: Sequence[FileResult], job: str) -> str:
    """Cost of each extra MB between consecutive worlds (fixed start-up costs cancel out)."""
    times: list[str] = []
    rss: list[str] = []
    for a, b in itertools.pairwise(worlds):
        ma, mb = a.runs.get(job), b.runs.get(job)
        if ma is None or mb is None or wall(ma) is None or wall(mb) is None:
            return "marginal: n/a"
        assert ma.wall_s is not None and mb.wall_s is not None
        d_mb = b.size_mb - a.size_mb
        times.append(f"{(mb.wall_s - ma.wall_s) / d_mb:.3f}")
        rss.append(f"{((mb.maxrss_kib or 0) - (ma.maxrss_kib or 0)) * 1024 / MB / d_mb:.2f}")
    names = " -> ".join(f"{w.size_mb:.0f}" for w in worlds)
    return (
        f"marginal per extra MB ({names} MB): time {', '.join(times)} s   RSS {', '.join(rss)} MB"
    )


def tool_version(argv: Sequence[str]) -> str:
    """First line of ``argv``'s output, for the record."""
    try:
        out = subprocess.run(list(argv), capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.strip().splitlines()[0] if out.strip() else "unknown"


def file_record(r: FileResult, baseline: Measurement) -> dict[str, object]:
    """One file's measurements and derived numbers, for the JSON file."""
    return {
        "name": r.name,
        "path": os.path.relpath(r.path, ROOT),
        "kind": r.kind,
        "size_bytes": r.size_bytes,
        "runs": {job: asdict(m) for job, m in r.runs.items()},
        "derived": asdict(derive(r, baseline)),
    }


def save_json(path: Path, results: Sequence[FileResult], baseline: Measurement, meta: dict) -> None:
    """Write all measurements and derived numbers."""
    data = {
        "meta": meta,
        "baseline": asdict(baseline),
        "targets": {
            "fmt_over_tovrmlx3d_max": TARGET_RATIO,
            "parse_net_mb_per_s_min": TARGET_PARSE_MBS,
            "fmt_rss_over_size_max": TARGET_RSS_RATIO,
            "linearity_tolerance": LINEAR_TOL,
        },
        "files": [file_record(r, baseline) for r in results],
        "linearity": linearity(results, baseline),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


# ----------------------------------------------------------------------------- command line


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description="vrmltools reader/writer speed benchmark (see bench/README.md)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="command templates (--cmd NAME=TEMPLATE, placeholders {python} {in} {out}):\n"
        + "\n".join(f"  {k:<9} {v}" for k, v in DEFAULT_TEMPLATES.items()),
    )
    ap.add_argument("--sizes", type=float, nargs="*", default=[5.0, 20.0, 50.0], metavar="MB")
    ap.add_argument("--corpus-largest", type=int, default=4, metavar="N")
    ap.add_argument("--corpus", type=Path, default=CORPUS, help="corpus folder")
    ap.add_argument("--repeat", type=int, default=1, metavar="R", help="best of R runs")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per command run")
    ap.add_argument("--json", type=Path, metavar="OUT", help="also save the results as JSON")
    ap.add_argument(
        "--python",
        default=os.environ.get("VRMLTOOLS_BENCH_PYTHON") or sys.executable,
        help="interpreter for the vrmltools commands (default: $VRMLTOOLS_BENCH_PYTHON "
        "or this interpreter)",
    )
    ap.add_argument(
        "--cmd",
        action="append",
        default=[],
        metavar="NAME=TEMPLATE",
        help="replace a command (ref, fmt, parse, baseline), e.g. to time a stand-in",
    )
    return ap.parse_args(argv)


def templates_from(overrides: Sequence[str]) -> dict[str, str]:
    """The default command templates with the --cmd overrides applied."""
    templates = dict(DEFAULT_TEMPLATES)
    for item in overrides:
        name, sep, template = item.partition("=")
        if not sep or name not in templates:
            raise SystemExit(f"--cmd wants NAME=TEMPLATE with NAME in {', '.join(templates)}")
        templates[name] = template
    return templates


def inputs(args: argparse.Namespace) -> Iterator[tuple[Path, str, str]]:
    """(path, kind, display name) of every file to measure."""
    for path in ensure_worlds(args.sizes):
        yield path, "world", path.name
    corpus = args.corpus.resolve()
    files = largest_corpus_files(corpus, args.corpus_largest)
    if args.corpus_largest > 0 and not files:
        print(f"corpus not found or empty: {args.corpus} (skipped)", file=sys.stderr)
    for path in files:
        rel = path.relative_to(corpus)
        yield path, "corpus", "corpus:" + (rel.name if len(rel.name) <= 19 else rel.name[-19:])


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    templates = templates_from(args.cmd)
    ref_exe = shlex.split(templates["ref"])[0]
    have_ref = shutil.which(ref_exe) is not None
    cfg = Config(args.python, templates, args.repeat, args.timeout, have_ref, child_env())
    results: list[FileResult] = []
    baseline = measure_baseline(cfg)
    with tempfile.TemporaryDirectory(prefix="vrmltools-bench-") as tmp:
        for path, kind, name in inputs(args):
            results.append(measure_file(path, kind, name, cfg, Path(tmp)))
    floor_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print_report(results, baseline, cfg, floor_kib)
    if args.json:
        meta = {
            "python": args.python,
            "templates": templates,
            "repeat": args.repeat,
            "tovrmlx3d": tool_version([ref_exe, "--version"]) if have_ref else None,
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
            "runner_maxrss_kib": floor_kib,
        }
        save_json(args.json, results, baseline, meta)
        print(f"saved {args.json}")
    return 0


def print_report(
    results: Sequence[FileResult], baseline: Measurement, cfg: Config, floor_kib: int
) -> None:
    """Print the header notes, the table and the linearity lines."""
    if not cfg.have_ref:
        ref = cfg.templates["ref"].split()[0]
        print(f"{ref} not found on PATH: absolute numbers only, no fmt/tovrmlx3d ratio")
    base = (
        f"{baseline.wall_s:.3f} s, {(baseline.maxrss_kib or 0) / 1024:.0f} MiB"
        if baseline.ok
        else f"FAILED ({baseline.error})"
    )
    print(f"baseline `{cfg.templates['baseline']}`: {base}; best of {cfg.repeat} run(s) per cell")
    print(
        f"note: a child's ru_maxrss is at least this runner's own peak RSS "
        f"({floor_kib / 1024:.0f} MiB), which it inherits at exec"
    )
    print("\n".join(table_lines(results, baseline, cfg.have_ref)))
    print("\n".join(linearity(results, baseline)))


if __name__ == "__main__":
    sys.exit(main())
