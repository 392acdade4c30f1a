"""``vrmltools hanim IN... [--json] [--strict] [--version 1.1]``: check H-Anim humanoids.

Exit 0 when every humanoid conforms (warnings allowed; ``--strict`` fails on them too),
1 when one does not or a file cannot be read, 2 on usage errors.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from vrmltools.cliutil import EXIT_ERRORS, EXIT_OK, UsageError, print_json
from vrmltools.errors import Diagnostic, printable

if TYPE_CHECKING:
    from vrmltools.hanim.checker import HanimReport, HumanoidReport

# The checker is imported when the command runs: every vrmltools command builds this parser,
# and start-up time counts on small files.


def add_commands(sub: argparse._SubParsersAction) -> None:
    cmd = sub.add_parser("hanim", help="check H-Anim 1.1 humanoids (files or folders)")
    cmd.add_argument("paths", nargs="+", metavar="IN")
    cmd.add_argument("--json", action="store_true", help="one JSON report on stdout")
    cmd.add_argument("--strict", action="store_true", help="warnings fail the check too")
    cmd.add_argument(
        "--version",
        default="1.1",
        dest="hanim_version",
        metavar="VERSION",
        help="the H-Anim version to check against (only 1.1)",
    )
    cmd.set_defaults(run=cmd_hanim)


@dataclass(frozen=True)
class FileResult:
    """One input: the checker's report (None when the file could not be read) and every
    diagnostic, the reader's first."""

    name: str
    report: HanimReport | None
    diagnostics: list[Diagnostic]


def check_file(name: str, version: str = "1.1") -> FileResult:
    from vrmltools.hanim.checker import check_humanoids
    from vrmltools.syntax.reader import read

    scene, diagnostics = read(name)
    if scene is None:
        return FileResult(name, None, diagnostics)  # the reader's errors say why
    report = check_humanoids(scene, version)
    return FileResult(name, report, [*diagnostics, *report.diagnostics])


def cmd_hanim(args: argparse.Namespace) -> int:
    from vrmltools.hanim.checker import SUPPORTED_VERSIONS

    if args.hanim_version not in SUPPORTED_VERSIONS:
        raise UsageError(
            f"H-Anim {args.hanim_version} is not supported; use --version "
            + " or ".join(SUPPORTED_VERSIONS)
        )
    from vrmltools.cli import vrml_files  # the CLI's folder walk (cli imports us lazily)

    files = list(vrml_files(args.paths))
    if not files:
        raise UsageError("no VRML files found")
    results = [check_file(name, args.hanim_version) for name in files]
    errors = sum(d.is_error for r in results for d in r.diagnostics)
    warnings = sum(not d.is_error for r in results for d in r.diagnostics)
    passed = errors + (warnings if args.strict else 0) == 0
    if args.json:
        print_json(as_json(results, errors, warnings, passed))
    else:
        for result in results:
            print(printable(format_result(result)))
        humanoids = [h for r in results if r.report for h in r.report.humanoids]
        good = sum(h.conformant for h in humanoids)
        print(
            f"{len(files)} files, {len(humanoids)} humanoids: {good} conformant, "
            f"{errors} errors, {warnings} warnings"
        )
    return EXIT_OK if passed else EXIT_ERRORS


def as_json(results: list[FileResult], errors: int, warnings: int, passed: bool) -> dict[str, Any]:
    return {
        "files": [
            {
                "file": r.name,
                "humanoids": [h.as_dict() for h in r.report.humanoids] if r.report else [],
                "diagnostics": [d.as_dict() for d in r.diagnostics],
            }
            for r in results
        ],
        "errors": errors,
        "warnings": warnings,
        "passed": passed,
    }


def format_result(result: FileResult) -> str:
    lines = []
    for humanoid in result.report.humanoids if result.report else []:
        lines.extend(summary_lines(humanoid))
    lines.extend(str(d) for d in result.diagnostics)
    return "\n".join(lines)


def summary_lines(report: HumanoidReport) -> list[str]:
    """The per-humanoid summary: name, version, joints and LOA, parts, animation."""
    from vrmltools.spec import hanim

    node = report.humanoid.node
    joints = report.labels("Joint")
    present = {p.name for p in report.humanoid.of_role("Joint")}
    loa = "none (no HumanoidRoot)" if report.loa is None else str(report.loa)
    if report.loa is not None and report.loa < 3:
        missing = sorted(hanim.loa_joints(report.loa + 1) - present)
        loa += f"; LOA {report.loa + 1} also needs {len(missing)}: {', '.join(missing[:8])}"
        loa += ", ..." if len(missing) > 8 else ""
    animated = report.animated
    verdict = "conformant" if report.conformant else "NOT conformant"
    wrapper = report.humanoid.proto
    inside = "" if wrapper is None else f", in the body of PROTO {wrapper}"
    named = f"DEF {node.name}, " if node.name else ""
    who = repr(report.name) if report.name else "without a name"
    lines = [
        f"{node.location}: humanoid {who} ({named}PROTO {node.type}{inside}): {verdict}",
        f"    version {report.version!r}; interfaces look like H-Anim {report.interface}",
        f"    joints: {len(joints)}, Level of Articulation {loa}",
        f"    segments: {len(report.labels('Segment'))}, sites: {len(report.labels('Site'))}, "
        f"displacers: {len(report.labels('Displacer'))}, "
        f"viewpoints: {len(report.viewpoints)}",
        f"    animated joints: {len(animated)}",
    ]
    for joint, channels in animated.items():
        by = sorted({f"{c['field']} by {c['source_type']}" for c in channels})
        lines.append(f"      {joint}: {len(channels)} ROUTEs ({'; '.join(by)})")
    return lines
