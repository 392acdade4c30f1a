"""Bytes in: gzip sniffed by content, BOM, cp1252 fallback; atomic writes."""

from __future__ import annotations

import errno
import gzip
import os
import signal
import subprocess
import sys
import tempfile

import pytest

import vrmltools
from vrmltools.errors import InputError, OutputError
from vrmltools.io import read_bytes, write_files, write_text

WORLD = b'#VRML V2.0 utf8\nWorldInfo { title "caf\xc3\xa9" }\n'


@pytest.mark.parametrize("name", ["w.wrl", "w.wrz", "w.wrl.gz", "w.txt"])
def test_gzip_is_detected_by_its_bytes_whatever_the_name(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(gzip.compress(WORLD))
    assert vrmltools.load(path).nodes[0]["title"] == "café"


def test_plain_text_named_gz_is_read_too(tmp_path):
    path = tmp_path / "w.wrl.gz"
    path.write_bytes(WORLD)
    assert vrmltools.load(path).nodes[0]["title"] == "café"


def test_corrupt_gzip_is_a_located_error(tmp_path):
    path = tmp_path / "w.wrl.gz"
    path.write_bytes(gzip.compress(WORLD)[:-12])
    with pytest.raises(InputError) as caught:
        vrmltools.load(path)
    assert caught.value.first.code == "V102" and str(path) in str(caught.value)


@pytest.mark.parametrize(("field", "at"), [("data", -6), ("length", -2)])
def test_a_wrong_gzip_trailer_is_placed_in_the_trailer(tmp_path, field, at):
    """zlib checks the trailer after inflating it all: the error points there, not at the
    member's first byte."""
    packed = bytearray(gzip.compress(WORLD + b"Group { }\n" * 2000))
    packed[at] ^= 0xFF
    path = tmp_path / "w.wrl.gz"
    path.write_bytes(bytes(packed))
    with pytest.raises(InputError) as caught:
        vrmltools.load(path)
    first = caught.value.first
    assert first.code == "V102" and f"incorrect {field} check" in first.message
    trailer = (
        range(len(packed) - 8, len(packed))
        if field == "data"
        else range(len(packed) - 4, len(packed))
    )
    assert first.location.offset in trailer


def test_gzip_members_read_as_one_world_and_a_corrupt_second_one_is_placed(tmp_path):
    head, tail = WORLD[:20], WORLD[20:]
    path = tmp_path / "w.wrl.gz"
    path.write_bytes(gzip.compress(head) + gzip.compress(tail))  # as gunzip: concatenated
    scene = vrmltools.load(path)
    assert scene.nodes[0]["title"] == "café" and not scene.diagnostics
    first = gzip.compress(head)
    path.write_bytes(first + gzip.compress(tail)[:-12])
    with pytest.raises(InputError) as caught:
        vrmltools.load(path)
    assert caught.value.first.code == "V102"
    assert caught.value.first.location.offset == len(path.read_bytes())  # where it ends


@pytest.mark.parametrize(("tail", "what"), [(b"JUNK\n", "5 bytes"), (bytes(512), "512 zero bytes")])
def test_bytes_after_the_gzip_data_are_a_warning_at_their_offset(tmp_path, tail, what):
    """gunzip ignores them too, but says so: a file appended to a .wrl.gz is not read."""
    packed = gzip.compress(WORLD)
    path = tmp_path / "w.wrl.gz"
    path.write_bytes(packed + tail)
    scene = vrmltools.load(path)
    assert scene.nodes[0]["title"] == "café"
    (warning,) = scene.diagnostics
    assert warning.code == "V108" and not warning.is_error
    assert warning.location.offset == len(packed) and what in warning.message
    assert vrmltools.parse(packed + tail).diagnostics[0].code == "V108"
    assert read_bytes(path) == WORLD  # no list asked for: nothing said, the same bytes


def test_bom_is_dropped(tmp_path):
    path = tmp_path / "w.wrl"
    path.write_bytes(b"\xef\xbb\xbf" + WORLD)
    scene = vrmltools.load(path)
    assert not scene.diagnostics and scene.nodes[0]["title"] == "café"


def test_cp1252_fallback_warns_with_the_place(tmp_path):
    path = tmp_path / "w.wrl"
    path.write_bytes(b'#VRML V2.0 utf8\nWorldInfo { title "caf\xe9 \x93q\x94" }\n')
    scene = vrmltools.load(path)
    assert scene.nodes[0]["title"] == "café \u201cq\u201d"
    (warning,) = scene.diagnostics
    assert warning.code == "V104" and (warning.location.line, warning.location.column) == (2, 23)


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read file"):
        vrmltools.load(tmp_path / "nope.wrl")


def test_input_is_never_modified(tmp_path):
    path = tmp_path / "w.wrl"
    path.write_bytes(WORLD)
    scene = vrmltools.load(path)
    scene.nodes[0].fields["title"] = "changed"
    assert path.read_bytes() == WORLD


def test_old_mac_line_ends(tmp_path):
    path = tmp_path / "w.wrl"
    path.write_bytes(b"#VRML V2.0 utf8\r# note\rGroup { children [ Shape { } ] }\r")
    scene = vrmltools.load(path)
    assert scene.comments == [" note"] and scene.nodes[0].type == "Group"


def test_atomic_write_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "out.wrl"
    write_text(target, "a")
    write_text(target, "b")
    assert target.read_text() == "b" and [p.name for p in tmp_path.iterdir()] == ["out.wrl"]


def _full_disk(fail_at: int):
    """An ``os.fsync`` that fails as a full disk does from its ``fail_at``-th call on."""
    calls = []
    real = os.fsync

    def fsync(fd: int) -> None:
        calls.append(fd)
        if len(calls) >= fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    return fsync


def test_a_set_of_files_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """The second file of a pair cannot be written: the first is not written either, and
    what was there stays; no temporary file is left."""
    first, second = tmp_path / "a.wrl", tmp_path / "a.vas"
    first.write_text("old")
    monkeypatch.setattr(os, "fsync", _full_disk(fail_at=2))
    with pytest.raises(OutputError) as caught:
        write_files([(first, b"new"), (second, b"stream")])
    assert str(caught.value).startswith(f"{second}: error: cannot write file: No space left")
    assert caught.value.first.code == "V107"
    assert first.read_text() == "old" and not second.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wrl"]


def test_an_output_that_cannot_be_made_is_a_located_error(tmp_path, monkeypatch):
    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(OutputError, match="cannot write file: Read-only file system"):
        write_text(tmp_path / "x.wrl", "a")
    monkeypatch.undo()
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="it is a folder"):
        write_text(tmp_path / "d", "a")


def test_an_output_that_is_a_device_is_written_into_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # so the writer's open returns
    try:
        write_text(fifo, "hello")
        assert os.read(reader, 100) == b"hello"
    finally:
        os.close(reader)
    assert fifo.is_fifo() and not fifo.is_file()  # still the FIFO, no file renamed over it


def test_an_input_past_the_size_limit_is_refused_not_read_whole(tmp_path):
    big = tmp_path / "big.wrl"
    big.write_bytes(b"#VRML V2.0 utf8\n" + b" " * 100)
    with pytest.raises(InputError, match="larger than 50 bytes"):
        read_bytes(big, max_bytes=50)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full here")
def test_standard_output_that_cannot_be_written_is_an_error_not_a_traceback(tmp_path):
    world = tmp_path / "w.wrl"
    world.write_bytes(WORLD)
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "vrmltools", "fmt", str(world)],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
        )
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "vrmltools fmt: error: No space left on device" in done.stderr


def test_replacing_a_file_keeps_its_mode_and_writes_through_a_symlink(tmp_path):
    target = tmp_path / "private.wrl"
    target.write_text("old")
    target.chmod(0o600)
    link = tmp_path / "link.wrl"
    link.symlink_to(target.name)
    write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o600  # --force keeps a private file private


def test_a_binary_input_is_read_once_so_a_pipe_reads_as_a_file(tmp_path):
    from vrmltools.io import read_magic

    data = b"VASMAGIC" + bytes(range(256)) * 400  # past the first 64 kB read
    source, fifo = tmp_path / "data", tmp_path / "in.fifo"
    source.write_bytes(data)
    os.mkfifo(fifo)
    copy = f"open({str(fifo)!r}, 'wb').write(open({str(source)!r}, 'rb').read())"
    writer = subprocess.Popen([sys.executable, "-c", copy])

    def hung(*_: object) -> None:  # a second open would wait for a writer forever
        raise TimeoutError("read_magic opened the FIFO twice")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(30)
    try:
        assert read_magic(str(fifo), b"VASMAGIC") == data
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        writer.kill()
        writer.wait(timeout=30)


def test_an_output_name_of_255_bytes_can_be_written(tmp_path):
    target = tmp_path / ("n" * 251 + ".wrl")
    write_text(str(target), "x")
    assert target.read_text() == "x" and os.listdir(tmp_path) == [target.name]
