"""``vrmltools x3d IN [-o OUT] [--encoding xml|classic] [--hanim proto|x3d] [--force]``."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from vrmltools.cliutil import EXIT_OK, check_output, emit, stdout_if_dash

if TYPE_CHECKING:
    from vrmltools.errors import Diagnostic
    from vrmltools.model.scene import Scene

# The writers (and lxml) are imported when the command runs: every vrmltools command builds
# this parser, and start-up time counts on small files.


def _classic(scene: Scene, hanim: str) -> tuple[bytes, list[Diagnostic]]:
    from vrmltools.x3d.classic import dump_x3dv

    text, diagnostics = dump_x3dv(scene, hanim=hanim)
    return text.encode("utf-8"), diagnostics


def _xml(scene: Scene, hanim: str) -> tuple[bytes, list[Diagnostic]]:
    from vrmltools.x3d.writer import dump_x3d

    return dump_x3d(scene, hanim=hanim)


ENCODERS = {"xml": _xml, "classic": _classic}


def cmd_x3d(args: argparse.Namespace) -> int:
    from vrmltools.io import write_bytes
    from vrmltools.syntax.reader import load

    args.output = stdout_if_dash(args.output)
    if args.output is not None:  # "-o ''" is a mistake, not standard output (as for fmt)
        check_output(args.output, [args.input], args.force)
    scene = load(args.input)
    data, diagnostics = ENCODERS[args.encoding](scene, args.hanim)
    emit([*scene.diagnostics, *diagnostics])
    if args.output is not None:
        write_bytes(args.output, data)
    else:
        sys.stdout.buffer.write(data)
    return EXIT_OK


def add_commands(sub: argparse._SubParsersAction) -> None:
    x3d = sub.add_parser("x3d", help="write a world as X3D (XML or classic encoding)")
    x3d.add_argument("input", metavar="IN")
    x3d.add_argument("-o", "--output", metavar="OUT", help="output file (default, or -: stdout)")
    x3d.add_argument(
        "--encoding",
        choices=tuple(ENCODERS),
        default="xml",
        help="xml (.x3d, default) or classic (.x3dv)",
    )
    x3d.add_argument(
        "--hanim",
        choices=("proto", "x3d"),
        default="proto",
        help="H-Anim 1.1 humanoids: keep their PROTOs (default) or write X3D HAnim nodes",
    )
    x3d.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    x3d.set_defaults(run=cmd_x3d)
