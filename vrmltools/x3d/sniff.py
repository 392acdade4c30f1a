"""Telling X3D XML from VRML97 by its first bytes (no XML library needed for that)."""

from __future__ import annotations


def looks_like_x3d_xml(data: bytes, name: str | None = None) -> bool:
    """XML: a ``<`` first, after a BOM and white space (a comment, a declaration, an element:
    VRML97 never starts so; the X3D reader then says whether it is X3D).  A file named
    ``.x3d`` with nothing in it is empty XML too, not an empty VRML97 world."""
    head = data[:256].removeprefix(b"\xef\xbb\xbf")
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):  # UTF-16, as XML allows (its BOM says which)
        head = head.decode("utf-16", "ignore").encode("utf-8")
    if name is not None and len(data) < 4096 and not data.strip():
        return name.lower().endswith(".x3d")
    return head.lstrip().startswith(b"<")
