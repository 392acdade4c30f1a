"""The ``vrmltools`` command's entry point: the CLI is imported inside it, so a Ctrl-C
while Python loads the parser and numpy ends the command like one later on (exit 130),
not with a traceback."""

from __future__ import annotations

from collections.abc import Sequence

INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it


def main(argv: Sequence[str] | None = None) -> int:
    try:
        from vrmltools.cli import main as run
    except KeyboardInterrupt:
        return INTERRUPTED
    return run(argv)
