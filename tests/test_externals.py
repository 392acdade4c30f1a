"""EXTERNPROTO and Inline URLs: local files on request, never the network or outside the base."""

from __future__ import annotations

from pathlib import Path

import pytest

from vrmltools import VrmlError, load
from vrmltools.model.scene import ExternProtoDeclaration
from vrmltools.writers.vrml97 import dump

HEADER = "#VRML V2.0 utf8\n"
LIBRARY = (
    HEADER
    + "PROTO Ball [ field SFFloat radius 1 ] { Shape { geometry Sphere { radius IS radius } } }\n"
)


def world(tmp_path: Path, url: str, inline: str = "") -> Path:
    path = tmp_path / "world" / "main.wrl"
    path.parent.mkdir(exist_ok=True)
    path.write_text(
        HEADER
        + f'EXTERNPROTO Ball [ field SFFloat radius ] "{url}"\n'
        + "Ball { radius 2 }\n"
        + (f'Inline {{ url "{inline}" }}\n' if inline else "")
    )
    return path


def codes(scene) -> list[str]:
    return [d.code for d in scene.diagnostics]


def externproto(scene) -> ExternProtoDeclaration:
    found = [s for s in scene.statements if isinstance(s, ExternProtoDeclaration)]
    assert len(found) == 1
    return found[0]


def test_unresolved_externproto_is_kept_as_declared(tmp_path: Path) -> None:
    scene = load(world(tmp_path, "lib.wrl#Ball"))
    assert externproto(scene).resolved is None
    assert 'EXTERNPROTO Ball [\n  field SFFloat radius\n]\n[ "lib.wrl#Ball" ]' in dump(scene)


def test_local_externproto_resolves_on_request(tmp_path: Path) -> None:
    path = world(tmp_path, "lib.wrl#Ball")
    (path.parent / "lib.wrl").write_text(LIBRARY)
    scene = load(path, resolve=True)
    resolved = externproto(scene).resolved
    assert resolved is not None and resolved.name == "Ball"
    assert not [c for c in codes(scene) if c.startswith("V5")]
    assert dump(scene) == dump(load(path))  # resolving never changes what is written


def test_a_url_without_a_name_means_the_files_first_proto(tmp_path: Path) -> None:
    """ISO/IEC 14772-1, 4.9.3: without ``#name`` the first PROTO of the file is used,
    whatever the EXTERNPROTO is called."""
    path = world(tmp_path, "lib.wrl")
    (path.parent / "lib.wrl").write_text(
        LIBRARY.replace("PROTO Ball", "PROTO Sphere2") + "PROTO Ball [ ] { Group { } }\n"
    )
    scene = load(path, resolve=True)
    resolved = externproto(scene).resolved
    assert resolved is not None and resolved.name == "Sphere2"
    assert not [c for c in codes(scene) if c.startswith("V5")]


def test_missing_files_are_warnings_and_the_declarations_stay(tmp_path: Path) -> None:
    scene = load(world(tmp_path, "missing.wrl#Ball", inline="nowhere.wrl"), resolve=True)
    assert sorted(codes(scene)) == ["V507", "V510"]  # the EXTERNPROTO, the Inline
    assert externproto(scene).urls == ["missing.wrl#Ball"]


def test_files_outside_the_base_folder_need_allow_outside(tmp_path: Path) -> None:
    (tmp_path / "lib.wrl").write_text(LIBRARY)
    path = world(tmp_path, "../lib.wrl#Ball")
    refused = load(path, resolve=True)
    assert "V509" in codes(refused) and externproto(refused).resolved is None
    allowed = load(path, resolve=True, allow_outside=True)
    assert externproto(allowed).resolved is not None


@pytest.mark.parametrize("url", ["http://example.com/lib.wrl#Ball", "urn:web3d:lib#Ball"])
def test_the_network_is_never_used(tmp_path: Path, url: str) -> None:
    scene = load(world(tmp_path, url), resolve=True)
    assert externproto(scene).resolved is None
    assert "V507" in codes(scene)


def test_interface_mismatch_is_an_error(tmp_path: Path) -> None:
    path = world(tmp_path, "lib.wrl#Ball")
    text = path.read_text().replace(
        "field SFFloat radius", "field SFFloat radius field SFColor tint"
    )
    path.write_text(text)
    (path.parent / "lib.wrl").write_text(LIBRARY)
    with pytest.raises(VrmlError) as caught:
        load(path, resolve=True)
    assert [d.code for d in caught.value.diagnostics if d.is_error] == ["V508"]
    assert "tint" in str(caught.value)


def test_inlines_load_on_request(tmp_path: Path) -> None:
    path = world(tmp_path, "lib.wrl#Ball", inline="room.wrl")
    (path.parent / "lib.wrl").write_text(LIBRARY)
    (path.parent / "room.wrl").write_text(HEADER + "DEF Floor Shape { geometry Box { } }\n")
    scene = load(path, resolve=True)
    assert "Floor" in scene.inlines["room.wrl"].defs


def test_an_inline_of_its_own_file_is_reported(tmp_path: Path) -> None:
    path = world(tmp_path, "lib.wrl#Ball", inline="main.wrl")
    assert "V512" in codes(load(path))


def test_a_finding_of_the_resolution_shows_its_line(tmp_path: Path) -> None:
    path = world(tmp_path, "lib.wrl#Ball")
    path.write_text(path.read_text().replace("field SFFloat radius ]", "field SFInt32 radius ]"))
    (path.parent / "lib.wrl").write_text(LIBRARY)
    with pytest.raises(VrmlError) as caught:
        load(path, resolve=True)
    (mismatch,) = [d for d in caught.value.diagnostics if d.code == "V508"]
    assert mismatch.source_line is not None and "EXTERNPROTO Ball" in mismatch.source_line
    assert "^" in str(mismatch)


def test_a_loaded_externproto_of_the_wrong_class_for_its_place_is_v305(tmp_path: Path) -> None:
    (tmp_path / "lib.wrl").write_text(
        HEADER
        + "PROTO Mat [ exposedField SFColor c 1 0 0 ] { Material { diffuseColor IS c } }\n"
        + "PROTO Holder [ exposedField SFNode g NULL ] { Shape { geometry IS g } }\n"
    )
    path = tmp_path / "main.wrl"
    path.write_text(
        HEADER
        + 'EXTERNPROTO Mat [ exposedField SFColor c ] "lib.wrl#Mat"\n'
        + 'EXTERNPROTO Holder [ exposedField SFNode g ] "lib.wrl#Holder"\n'
        + "Shape { geometry Mat { } }\n"  # a Material where geometry goes
        + "Holder { g Material { } }\n"  # the loaded body puts g in Shape.geometry
        + "Shape { appearance Appearance { material Mat { } } geometry Holder { } }\n"
    )  # last: Mat is a right material; Holder loads as a Shape, which is no geometry
    assert load(path).diagnostics == []  # unresolved, the classes are not known
    found = load(path, resolve=True).diagnostics
    places = [(d.code, d.location.line, d.location.column) for d in found]
    assert places == [("V305", 4, 18), ("V305", 5, 12), ("V305", 6, 61)]
    assert found[0].source_line == "Shape { geometry Mat { } }"
