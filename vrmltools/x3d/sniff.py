"""Telling X3D XML from VRML97 by its first bytes (no XML library needed for that)."""

from __future__ import annotations

from vrmltools.io import UTF8_BOM, wide_encoding


def looks_like_x3d_xml(data: bytes, name: str | None = None) -> bool:
    """XML: a ``<`` first, after a BOM and white space (a comment, a declaration, an element:
    VRML97 never starts so; the X3D reader then says whether it is X3D).  UTF-16, UTF-32 and
    EBCDIC are looked at in their own characters (the reader says which it takes).  A file
    named ``.x3d`` with nothing in it is empty XML too, not an empty VRML97 world."""
    head = data[:256].removeprefix(UTF8_BOM)
    encoding = wide_encoding(head)
    if encoding is not None:
        head = head[encoding.bom :].decode(encoding.codec, "ignore").encode("utf-8")
    if name is not None and len(data) < 4096 and not data.strip():
        return name.lower().endswith(".x3d")
    return head.lstrip().startswith(b"<")
