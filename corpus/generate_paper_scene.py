"""Generate the paper-sized benchmark scene ("Lovely Mimi": 99 channels, 60 s at 30 fps).

    PYTHONPATH=. python corpus/generate_paper_scene.py -o out/lovely_mimi.wrl

The world is ~8 MB, so it is not kept in the repository; it is made on demand, the same
bytes every time from the same clips (see ``vrmltools.mocap.paper_scene``).  The clips are
the CMU BVH files in ``../shared/mocap`` (``--mocap`` for another copy).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from vrmltools.cliutil import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, UsageError, check_output
from vrmltools.errors import VrmlError
from vrmltools.io import write_text
from vrmltools.mocap.paper_scene import DURATION_S, FPS, paper_scene
from vrmltools.writers.vrml97 import dump

DEFAULT_MOCAP = Path(__file__).resolve().parents[2] / "shared" / "mocap"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", required=True, metavar="OUT.wrl")
    parser.add_argument("--mocap", default=str(DEFAULT_MOCAP), help="folder of the BVH clips")
    parser.add_argument("--duration", type=float, default=DURATION_S, help="seconds (60)")
    parser.add_argument("--fps", type=float, default=FPS, help="frames per second (30)")
    parser.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    args = parser.parse_args(argv)
    try:
        check_output(args.output, [], args.force)
        if not Path(args.mocap).is_dir():
            raise UsageError(f"no clip folder {args.mocap}; give one with --mocap")
        if not (args.duration > 0 and args.fps > 0):
            raise UsageError("--duration and --fps must be positive")
        write_text(args.output, dump(paper_scene(args.mocap, args.duration, args.fps)))
    except UsageError as error:
        print(f"generate_paper_scene: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except VrmlError as error:
        print(error.report(), file=sys.stderr)
        return EXIT_ERRORS
    print(f"{args.output}: {args.duration:g} s at {args.fps:g} fps")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
