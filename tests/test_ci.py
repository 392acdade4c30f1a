"""CI runs exactly the README's test command."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text("utf-8")
    ci = (ROOT / ".ci" / "run").read_text("utf-8").splitlines()
    command = ci[-1]
    assert command.startswith("python -m pip install")
    assert f"\n{command}\n" in readme


def test_the_readme_quickstart_runs_as_written(tmp_path, monkeypatch, capsys) -> None:
    """The library example, run as the README shows it, on the bundled bouncing ball with
    a ``Mesh`` added: what its comments promise holds."""
    import numpy as np

    readme = (ROOT / "README.md").read_text("utf-8")
    code = readme.split("## Quickstart (library)", 1)[1].split("```python\n", 1)[1]
    code = code.split("```", 1)[0]
    world = (ROOT / "corpus" / "examples" / "bouncing_ball.wrl").read_text("utf-8")
    mesh = "Shape { geometry DEF Mesh IndexedFaceSet { coord Coordinate { point [0 0 0, 1 0 0, 0 1 0] } coordIndex [0 1 2 -1] } }\n"
    (tmp_path / "world.wrl").write_text(world + mesh, "utf-8")
    monkeypatch.chdir(tmp_path)
    found: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), found)
    assert found["ball"]["translation"] == (0.0, 0.5, 0.0)  # type: ignore[index]
    assert found["ball"]["scale"] == (1.0, 1.0, 1.0)  # type: ignore[index]
    coords = found["coords"]
    assert isinstance(coords, np.ndarray) and coords.shape == (3, 3)
    assert "#VRML V2.0 utf8" in capsys.readouterr().out
    assert (tmp_path / "out.wrl").read_text("utf-8").startswith("#VRML V2.0 utf8")
