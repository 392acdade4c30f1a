"""Subcommands of the stream feature: split, decode, stream-info, diff."""

from __future__ import annotations

import argparse
import json
import os
import sys

from vrmltools.cliutil import EXIT_ERRORS, EXIT_OK, UsageError, check_output, emit
from vrmltools.io import read_bytes, write_text
from vrmltools.syntax.reader import load
from vrmltools.writers.vrml97 import dump


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} must be a positive number")
    return value


def folder_of(path: str) -> None:
    """Refuse an output whose folder does not exist (no traceback from the atomic write)."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{path}: the folder {folder} does not exist")


def cmd_split(args: argparse.Namespace) -> int:
    from vrmltools.stream.split import split_file, stem

    if not os.path.isdir(args.output):
        if os.path.exists(args.output):
            raise UsageError(f"{args.output} is not a folder")
        try:
            os.makedirs(args.output)
        except OSError as failure:
            raise UsageError(f"cannot make {args.output}: {failure.strerror}") from None
    base = os.path.join(args.output, stem(args.input))
    for out in (base + ".wrl", base + ".vas"):
        check_output(out, [args.input], args.force)
    structure, stream, diagnostics = split_file(
        args.input, args.output, packet=args.packet, fps=args.fps, duration=args.duration
    )
    emit(diagnostics)
    print(f"{structure}\n{stream}")
    return EXIT_OK


def cmd_decode(args: argparse.Namespace) -> int:
    from vrmltools.stream.decode import LevelError, decode_scene

    check_output(args.output, [args.structure, args.stream], args.force)
    folder_of(args.output)
    scene = load(args.structure)
    try:
        decoded = decode_scene(scene, read_bytes(args.stream), args.stream, args.level)
    except LevelError as mistake:
        raise UsageError(str(mistake)) from None
    for fault in decoded.errors:
        print(fault.report(), file=sys.stderr)
    emit(decoded.diagnostics)
    write_text(args.output, dump(decoded.scene))
    return EXIT_ERRORS if decoded.errors or decoded.diagnostics else EXIT_OK


def cmd_stream_info(args: argparse.Namespace) -> int:
    from vrmltools.stream.info import annotate, format_stream_info, stream_info

    data = read_bytes(args.stream)
    if args.hex:
        print(annotate(data, args.stream), end="")
        return EXIT_OK
    info = stream_info(data, args.stream)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(format_stream_info(info), end="")
    return EXIT_ERRORS if info["errors"] else EXIT_OK


def cmd_diff(args: argparse.Namespace) -> int:
    from vrmltools.anim.diff import diff_scenes, format_diff

    if args.plot is not None:
        check_output(args.plot, [args.a, args.b], args.force)
        folder_of(args.plot)
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UsageError(
                "--plot needs matplotlib, which is not installed (pip install 'vrmltools[plot]')"
            ) from None
    a, b = load(args.a), load(args.b)
    report = diff_scenes(a, b, tolerance=args.tolerance, angle_tolerance=args.angle_tolerance)
    if args.plot is not None:
        from vrmltools.anim.plot import plot_errors

        plot_errors(report, args.plot)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(format_diff(report), end="")
    return EXIT_OK if report.passed else EXIT_ERRORS


def add_commands(sub: argparse._SubParsersAction) -> None:
    split = sub.add_parser(
        "split", help="split a world into stripped structure (.wrl) and stream (.vas)"
    )
    split.add_argument("input", metavar="IN")
    split.add_argument("-o", "--output", metavar="OUTDIR", required=True)
    split.add_argument(
        "--packet", type=positive, default=1.0, metavar="S", help="seconds per packet (default 1)"
    )
    split.add_argument(
        "--fps",
        type=positive,
        metavar="N",
        help="resample to N full frames a second (default: keep the keys)",
    )
    split.add_argument(
        "--duration",
        type=positive,
        metavar="S",
        help="stream length in seconds (default: the longest cycle)",
    )
    split.add_argument("--force", action="store_true", help="overwrite existing outputs")
    split.set_defaults(run=cmd_split)

    decode = sub.add_parser("decode", help="merge a .vas stream back into its structure")
    decode.add_argument("structure", metavar="STRUCT.wrl")
    decode.add_argument("stream", metavar="STREAM.vas")
    decode.add_argument("-o", "--output", metavar="OUT.wrl", required=True)
    decode.add_argument(
        "--level",
        type=int,
        default=0,
        metavar="K",
        help="bit-rate level to decode (default 0, lossless)",
    )
    decode.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    decode.set_defaults(run=cmd_decode)

    info = sub.add_parser("stream-info", help="header, channel table and packets of a .vas")
    info.add_argument("stream", metavar="STREAM.vas")
    info.add_argument("--json", action="store_true")
    info.add_argument("--hex", action="store_true", help="annotated hex dump, field by field")
    info.set_defaults(run=cmd_stream_info)

    diff = sub.add_parser("diff", help="compare the animation of two worlds")
    diff.add_argument("a", metavar="A.wrl")
    diff.add_argument("b", metavar="B.wrl")
    diff.add_argument("--json", action="store_true")
    diff.add_argument(
        "--tolerance",
        type=float,
        default=1e-4,
        metavar="T",
        help="value error allowed, scene units (default 1e-4)",
    )
    diff.add_argument(
        "--angle-tolerance",
        type=float,
        default=0.01,
        metavar="D",
        help="rotation error allowed, degrees (default 0.01)",
    )
    diff.add_argument("--plot", metavar="OUT.png", help="error over time per channel (matplotlib)")
    diff.add_argument("--force", action="store_true", help="overwrite the plot if it exists")
    diff.set_defaults(run=cmd_diff)
