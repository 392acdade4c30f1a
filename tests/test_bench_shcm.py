"""bench/shcm.py runs on a short paper scene: every level within budget, errors and plot."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

from vrmltools.stream.fanout import usable_cpus

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench" / "shcm.py"
MOCAP = ROOT.parent / "shared" / "mocap"


def bench_module():
    spec = importlib.util.spec_from_file_location("bench_shcm", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
def test_bench_reports_budgets_errors_speeds_and_draws_the_curves(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out, png = tmp_path / "r.json", tmp_path / "rd.png"
    argv = ["--seconds", "3", "--rates", "10k,40k", "--methods", "paper,rd", "--repeat", "2"]
    assert bench_module().main([*argv, "--plot", str(png), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    rows = result["rows"]
    assert {(r["method"], r["rate"]) for r in rows} == {
        (m, r) for m in ("paper", "rd") for r in (10000.0, 40000.0)
    }
    assert all(r["largest_bits"] <= r["budget_bits"] for r in rows)
    assert len(rows[0]["errors"]) == 4  # the four characters
    for errors in (e for r in rows for e in r["errors"].values()):
        assert errors["max"] <= errors["all_max"]  # the Joints are some of the points measured
    rd = {r["rate"]: r["errors"]["a_hanim_humanoid"]["mean"] for r in rows if r["method"] == "rd"}
    assert rd[40000.0] < rd[10000.0]
    assert png.stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "budgets never exceeded: met" in printed and "encode" in printed
    assert "parsing the VRML text" in printed  # the encode's share the reader takes
    # the parse is timed inside the one-process encodes, so it is a part of each of them
    for speed in result["speeds"].values():  # one culling process, and split's default
        assert 0 < speed["parse_s"] < speed["encode_s"] and speed["encode_jobs_s"] > 0
        assert len(speed["level_encode_s"]) == 2  # each level alone, the parse in each
        assert all(speed["parse_s"] < s for s in speed["level_encode_s"])
        assert speed["jobs"] == usable_cpus()
    assert ("split's default here" in printed) == (usable_cpus() > 1)
    if shutil.which("tovrmlx3d"):  # the same run's reference, beside each method's encode
        assert result["tovrmlx3d_s"] > 0 and printed.count("x tovrmlx3d's time") == 2
    else:
        assert result["tovrmlx3d_s"] is None
