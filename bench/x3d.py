"""X3D writer benchmark: ``vrmltools x3d`` against ``tovrmlx3d --encoding=xml`` in one run.

Usage::

    python bench/x3d.py [--sizes 5 20] [--corpus-largest 4] [--repeat 1]

Both commands read the same VRML97 file and write X3D XML (vrmltools to a temporary file,
tovrmlx3d to /dev/null); the ratio is vrmltools' wall time over tovrmlx3d's, best of
``--repeat`` runs each, and the target is at most 0.7.  The worlds come from
``bench/gen_worlds.py`` (generated into ``bench/worlds/`` when missing), the corpus files are
the largest VRML97 files of ``../shared/corpus``.  The helpers are ``bench/run.py``'s.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import (  # bench/ is not a package: run.py is found through sys.path
    CORPUS,
    ROOT,
    best_of,
    child_env,
    data_size,
    ensure_worlds,
    expand,
    largest_corpus_files,
)

TARGET_RATIO = 0.7
OURS = "{python} -m vrmltools x3d {in} -o {out} --force"
THEIRS = "tovrmlx3d --encoding=xml {in}"


def measure(path: Path, repeat: int, tmp: Path) -> tuple[float | None, float | None, str]:
    env = child_env()
    out = tmp / (path.name + ".x3d")
    ours = best_of(expand(OURS, sys.executable, path, out), repeat, env, ROOT, 600)
    theirs = best_of(expand(THEIRS, sys.executable, path, None), repeat, env, ROOT, 600)
    note = ours.error or theirs.error or theirs.partial or ""
    return ours.wall_s, theirs.wall_s, note


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="*", default=[5, 20])
    parser.add_argument("--corpus-largest", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args(argv)
    if shutil.which("tovrmlx3d") is None:
        print("tovrmlx3d is not installed (Debian package view3dscene)", file=sys.stderr)
        return 2
    files = ensure_worlds(args.sizes) + largest_corpus_files(CORPUS, args.corpus_largest)
    print(f"{'file':<44} {'MB':>7} {'x3d s':>8} {'tovrmlx3d s':>12} {'ratio':>7}")
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="bench-x3d-") as tmp:
        for path in files:
            ours, theirs, note = measure(path, args.repeat, Path(tmp))
            # a partial read of tovrmlx3d (LOD.level, ORACLE_NOTES D1) is no reference
            ratio = ours / theirs if ours and theirs and not note else None
            worst = max(worst, ratio or 0.0)
            verdict = "" if ratio is None else ("ok" if ratio <= TARGET_RATIO else "SLOW")
            print(
                f"{path.name[:44]:<44} {data_size(path) / 1e6:>7.2f} {_s(ours):>8} "
                f"{_s(theirs):>12} {_s(ratio):>7} {verdict} {note[:60]}"
            )
    print(f"worst ratio {worst:.2f} (target <= {TARGET_RATIO}; files with a full reference)")
    return 0 if worst <= TARGET_RATIO else 1


def _s(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


if __name__ == "__main__":
    sys.exit(main())
