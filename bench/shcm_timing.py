"""Encode and decode times of one SHCM method, in a process of their own.

``bench/shcm.py`` runs this for each method so that its own data (the parsed scenes, the
reference poses, the other methods' results) does not weigh on the timings: in its
process the same decode measured 15-40% slower, more the more it held.

    python bench/shcm_timing.py SCENE.wrl STREAM.vas JOB

``JOB`` is JSON: ``{"rates": [...], "packet": 1.0, "repeat": 3, "options": {...},
"priorities": "..."}`` (``options``: the method's ``RateOptions`` fields, ``priorities`` its
hand corrections as a ``--priorities`` file's text; ``STREAM.vas`` is what they make of
``SCENE.wrl``).  Prints JSON: ``decode_s`` per level (unpack the level and rebuild its
Interpolators), ``encode_s`` (parse, split at every rate, pack) and ``parse_s`` (the
parse alone, a part of ``encode_s``), each the best of ``repeat`` runs; the decodes run
first, in a process that has read nothing else.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from vrmltools.shcm.priority import parse_priority_rules
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.pack import pack, unpack_lenient
from vrmltools.stream.packets import channels_from_packets
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse


def best_of(repeat: int, run: Callable[[], object]) -> float:
    """The shortest of ``repeat`` timed runs, garbage collected before each."""
    shortest = math.inf
    for _ in range(repeat):
        gc.collect()  # no garbage of an earlier run collected inside this one's timing
        start = time.perf_counter()
        run()
        shortest = min(shortest, time.perf_counter() - start)
    return shortest


def main(argv: list[str]) -> int:
    data = Path(argv[1]).read_bytes()
    job = json.loads(argv[2])
    options = RateOptions(tuple(job["rates"]), **job["options"])
    rules = parse_priority_rules(job.get("priorities", ""))

    def decode(level: int) -> Callable[[], object]:
        return lambda: channels_from_packets(unpack_lenient(data, level=level).stream, level)

    decode_s = [best_of(job["repeat"], decode(k)) for k in range(len(options.rates))]
    text = Path(argv[0]).read_text(encoding="utf-8")

    def encode() -> bytes:
        result = split_scene(parse(text), packet=job["packet"], rates=options, rules=rules)
        return pack(result.stream)

    encode_s = best_of(job["repeat"], encode)
    parse_s = best_of(job["repeat"], lambda: parse(text))
    print(json.dumps({"encode_s": encode_s, "decode_s": decode_s, "parse_s": parse_s}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
