"""What a wheel ships: every data file the package reads matches the package-data patterns."""

from __future__ import annotations

import fnmatch
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]


def test_every_data_file_in_the_package_ships_in_the_wheel() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["tool"]["setuptools"]
    patterns = config["package-data"]["*"]
    package = ROOT / "vrmltools"
    data = [
        p
        for p in package.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".py", ".pyc")
    ]
    assert data, "the package reads data tables; none found"
    missing = [
        str(p.relative_to(ROOT))
        for p in data
        if not any(fnmatch.fnmatch(p.name, pat) for pat in patterns)
    ]
    assert not missing, f"not shipped (add a pattern to package-data): {missing}"
