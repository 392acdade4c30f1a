"""Inline and EXTERNPROTO URLs: local files only, resolved on request.

Never the network; never outside the base directory unless allowed.  Unresolved references
stay in the scene exactly as declared.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from vrmltools.codes import CODES
from vrmltools.errors import Diagnostic, VrmlError
from vrmltools.model.scene import ExternProtoDeclaration, Node, ProtoDeclaration, Scene

REMOTE_SCHEMES = ("http", "https", "ftp", "urn", "data", "javascript", "vrmlscript", "ecmascript")


def local_target(url: str, base: Path) -> tuple[Path, str | None] | None:
    """The local file a URL names (relative to ``base``) and its ``#fragment``; None if remote."""
    parsed = urlparse(url)
    if parsed.scheme.lower() in REMOTE_SCHEMES or parsed.netloc:
        return None
    if parsed.scheme and parsed.scheme.lower() != "file" and len(parsed.scheme) > 1:
        return None  # another scheme (a single letter is a Windows drive)
    path = unquote(parsed.path)
    if not path:
        return None
    return (base / path).resolve(), parsed.fragment or None


def inline_urls(scene: Scene) -> Iterator[tuple[Node, str]]:
    for node in scene.walk(protos=True, unique=True):
        if node.type == "Inline" and node.spec is not None and node.spec.builtin:
            for url in node.get("url") or []:
                yield node, url


def self_inclusions(scene: Scene) -> list[Diagnostic]:
    """Inlines whose URL is the file itself (a browser would recurse forever)."""
    if scene.filename is None:
        return []
    own = Path(scene.filename).resolve()
    found = []
    for node, url in inline_urls(scene):
        target = local_target(url, own.parent)
        if target is not None and target[0] == own:
            found.append(
                Diagnostic("V512", f"Inline url {url!r} is this file itself", node.location)
            )
    return found


@dataclass
class Resolution:
    """What resolving a scene's external references found."""

    resolved: list[str] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)


# codes whose messages hold no text of the file (the system's reason, a size, an encoding)
_OWN_WORDS = frozenset({"V101", "V102", "V103", "V115"})


def why_unreadable(found: Diagnostic) -> str:
    """Why another file cannot be read, short: the code's title and where, never the
    message itself, which may quote the file (a file outside the base folder may be
    anything: its first line shown in a syntax error is not for this report)."""
    reason = found.message if found.code in _OWN_WORDS else CODES[found.code].title
    at = found.location
    where = f"{Path(at.file).name}:{at.line}:{at.column}, " if at and at.file and at.line else ""
    return f"{reason} ({where}{found.code})"


def _inside(path: Path, base: Path) -> bool:
    try:
        path.relative_to(base)
    except ValueError:
        return False
    return True


def resolve_externals(
    scene: Scene,
    *,
    allow_outside: bool = False,
    inlines: bool = True,
    _depth: int = 0,
    _loading: frozenset[Path] = frozenset(),
) -> Resolution:
    """Load local EXTERNPROTO targets (``extern.resolved``) and Inlines (``scene.inlines``)."""
    from vrmltools.syntax.reader import load

    result = Resolution()
    if scene.filename is None:
        return result
    own = Path(scene.filename).resolve()
    base = own.parent
    loading = _loading | {own}
    cache: dict[Path, Scene | None] = {}

    def open_scene(path: Path, location: object) -> Scene | None:
        if path in cache:
            return cache[path]
        cache[path] = None
        if path in loading:
            return None  # a cycle; Inline self-inclusion is reported on its own
        if not allow_outside and not _inside(path, base):
            result.diagnostics.append(
                Diagnostic("V509", f"{path.name} is outside {base}; not loaded", location)  # type: ignore[arg-type]
            )
            return None
        if not path.is_file():
            return None
        try:
            loaded = load(path)
        except VrmlError as error:
            why = why_unreadable(error.first)
            result.diagnostics.append(
                Diagnostic("V510", f"cannot read {path.name}: {why}", location)  # type: ignore[arg-type]
            )
            return None
        if _depth < 8:
            inner = resolve_externals(
                loaded,
                allow_outside=allow_outside,
                inlines=inlines,
                _depth=_depth + 1,
                _loading=loading,
            )
            result.diagnostics.extend(inner.diagnostics)
        cache[path] = loaded
        return loaded

    for extern in _externprotos(scene):
        if extern.resolved is not None:
            continue
        for url in extern.urls:
            target = local_target(url, base)
            if target is None:
                continue
            loaded = open_scene(target[0], extern.location)
            proto = _find_proto(loaded, target[1]) if loaded else None
            if proto is not None:
                _check_interface(extern, proto, result)
                extern.resolved = proto
                result.resolved.append(url)
                break
        else:
            result.diagnostics.append(
                Diagnostic(
                    "V507", f"EXTERNPROTO {extern.name}: no local file declares it", extern.location
                )
            )
    if inlines:
        _resolve_inlines(scene, base, open_scene, result)
    return result


def _resolve_inlines(
    scene: Scene, base: Path, open_scene: Callable[[Path, Any], Scene | None], result: Resolution
) -> None:
    """Each Inline loads its first local URL that reads; one with none that does is reported."""
    urls: dict[int, tuple[Node, list[str]]] = {}
    for node, url in inline_urls(scene):
        urls.setdefault(id(node), (node, []))[1].append(url)
    for node, candidates in urls.values():
        local = [(url, target[0]) for url in candidates if (target := local_target(url, base))]
        for url, path in local:
            loaded = scene.inlines.get(url) or open_scene(path, node.location)
            if loaded is not None:
                scene.inlines[url] = loaded
                result.resolved.append(url)
                break
        else:
            if local and not any(path.exists() for _, path in local):
                names = ", ".join(repr(url) for url, _ in local)
                result.diagnostics.append(
                    Diagnostic("V510", f"Inline file {names} does not exist", node.location)
                )


def _externprotos(scene: Scene) -> Iterator[ExternProtoDeclaration]:
    from vrmltools.model.scene import walk_statements

    for statement in walk_statements(scene.statements, protos=True, unique=True):
        if isinstance(statement, ExternProtoDeclaration):
            yield statement


def _find_proto(scene: Scene, name: str | None) -> ProtoDeclaration | None:
    """The PROTO a URL's ``#name`` names, or without one the file's first (ISO/IEC
    14772-1, 4.9.3: the EXTERNPROTO's own name plays no part)."""
    for statement in scene.statements:
        if not isinstance(statement, (ProtoDeclaration, ExternProtoDeclaration)):
            continue
        if not name or statement.name == name:
            return statement if isinstance(statement, ProtoDeclaration) else statement.resolved
    return None


def _check_interface(
    extern: ExternProtoDeclaration, proto: ProtoDeclaration, result: Resolution
) -> None:
    declared = {d.name: (d.access, d.type) for d in proto.interface}
    for decl in extern.interface:
        if declared.get(decl.name) != (decl.access, decl.type):
            have = declared.get(decl.name)
            what = f"{have[0]} {have[1]}" if have else "nothing"
            result.diagnostics.append(
                Diagnostic(
                    "V508",
                    f"EXTERNPROTO {extern.name}: {decl.access} {decl.type} {decl.name} is "
                    f"{what} in the PROTO",
                    decl.location,
                )
            )


__all__ = ["Resolution", "local_target", "resolve_externals", "self_inclusions"]
