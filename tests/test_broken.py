"""Every file of ../shared/corpus/broken ends in a located error or warning, never a crash."""

from __future__ import annotations

import pytest

from corpus import broken_files, ids
from vrmltools.cli import main
from vrmltools.syntax.reader import read

FILES = broken_files()
pytestmark = pytest.mark.skipif(not FILES, reason="../shared/corpus is absent")

# Files in broken/ that are valid VRML97, and why they are there.
VALID = {
    "broken/titania/Interpolation/ComposeSFVec3f.wrl": "an EXTERNPROTO dependency (MANIFEST)",
    "broken/titania/Interpolation/LineTrail.wrl": "an EXTERNPROTO dependency (MANIFEST)",
    "broken/titania/Extrusion/wrong1.wrl": "Titania's Extrusion rendering case: the spine "
    "folds back, which VRML97 allows; the counts and types are all valid",
}


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_broken_file_gets_located_diagnostics(entry):
    scene, diagnostics = read(entry.path)  # raises nothing but VrmlError, which read catches
    if entry.rel in VALID:
        assert scene is not None and not diagnostics
        return
    assert diagnostics, "a broken file must get an error or a warning"
    for diagnostic in diagnostics:
        loc = diagnostic.location
        assert loc is not None and loc.file == str(entry.path)
        assert loc.line > 0 or loc.offset is not None
        assert str(diagnostic).startswith(f"{entry.path}:")


@pytest.mark.parametrize("entry", FILES, ids=ids(FILES))
def test_fmt_of_broken_file_writes_nothing_half_done(entry, tmp_path, capsys):
    out = tmp_path / "out.wrl"
    code = main(["fmt", str(entry.path), "-o", str(out)])
    assert code in (0, 1)
    assert out.exists() == (code == 0)
    assert list(tmp_path.iterdir()) == ([out] if code == 0 else [])  # no temp file left
    if code == 1:
        assert f"{entry.path}:" in capsys.readouterr().err
