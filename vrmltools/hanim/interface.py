"""PROTO interfaces against H-Anim 1.1 (facts sheet §1), and which version they look like.

Each declared item is compared by name with the 1.1 item: its type (a wrong type breaks
instances and ROUTEs: error), its access kind and default (warnings).  Items 1.1 does not
have are a later version's (200x / 2.0, facts sheet §6) or an extension (robot models add
jointType, jointAxis...): warnings.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from vrmltools.errors import Diagnostic, Location
from vrmltools.model.scene import FieldDecl, ProtoDeclaration
from vrmltools.spec import hanim
from vrmltools.spec.nodes import NodeType
from vrmltools.syntax.reader import read_value

GENERATIONS = ("1.1", "200x", "2.0")


def declared_items(spec: NodeType) -> dict[str, FieldDecl]:
    """The PROTO's (or EXTERNPROTO's) interface declarations by name."""
    declaration = spec.declaration
    items = getattr(declaration, "interface", [])
    return {d.name: d for d in items}


def generation(specs: Iterable[tuple[str, NodeType]]) -> str:
    """The latest H-Anim version whose items these (role, interface) pairs have."""
    found = "1.1"
    for role, spec in specs:
        for name in spec.fields:
            later = hanim.later_fields()[role].get(name)
            if later is not None and later.version in GENERATIONS:
                found = max(found, later.version, key=GENERATIONS.index)
    return found


def check_interface(role: str, spec: NodeType) -> Iterator[Diagnostic]:
    """Diagnostics for one role PROTO's interface against H-Anim 1.1."""
    where = _location(spec)
    standard = hanim.interfaces()[role]
    declared = declared_items(spec)
    has_defaults = isinstance(spec.declaration, ProtoDeclaration)  # EXTERNPROTOs have none
    kind = f"{role} PROTO {spec.name}"
    if spec.name != role:
        later = spec.name == f"HAnim{role}"
        yield Diagnostic(
            "H109",
            f"{kind}: H-Anim 1.1 names this PROTO {role}"
            + (" (HAnim" + role + " is the 2.0 binding's name)" if later else ""),
            where,
            hint=f"rename the PROTO {role}: applications find H-Anim 1.1 parts by type name",
        )
    for name, item in standard.items():
        decl = declared.get(name)
        if decl is None:
            if not (name == "humanoidBody" and "skeleton" in declared):  # H108 says it
                yield from _missing(kind, item, where)
            continue
        at = decl.location or where
        if decl.type != item.type:
            yield Diagnostic(
                "H101",
                f"{kind}: {name} is {decl.type}; H-Anim 1.1 declares {item.type}",
                at,
                hint=f"declare it as {item.access} {item.type} {name}",
            )
            continue
        if decl.access != item.access:
            yield Diagnostic(
                "H102",
                f"{kind}: {name} is declared {decl.access}; H-Anim 1.1 has {item.access}",
                at,
                hint=f"declare it as {item.access} {item.type} {name}",
            )
        given = has_defaults and item.default and decl.access in ("field", "exposedField")
        same = _same_rotation if item.type == "SFRotation" else _same
        if given and not same(decl.value, read_value(item.default, item.type)):
            yield Diagnostic(
                "H103",
                f"{kind}: the default of {name} differs from H-Anim 1.1 ({item.default})",
                at,
                hint=f"use the standard default {item.default}",
            )
    for name, decl in declared.items():
        if name in standard:
            continue
        yield _extra(kind, role, decl, decl.location or where)


def _missing(kind: str, item: hanim.InterfaceItem, where: Location | None) -> Iterator[Diagnostic]:
    text = f"{item.access} {item.type} {item.name} {item.default}".rstrip()
    if item.required == "yes":
        yield Diagnostic(
            "H104",
            f"{kind} lacks {item.name}, which H-Anim 1.1 requires",
            where,
            hint=f"add {text}",
        )
    elif item.required == "no":
        yield Diagnostic(
            "H105", f"{kind} lacks the H-Anim 1.1 item {item.name}", where, hint=f"add {text}"
        )


def _extra(kind: str, role: str, decl: FieldDecl, where: Location | None) -> Diagnostic:
    later = hanim.later_fields()[role].get(decl.name)
    if later is not None and later.version in GENERATIONS:
        return Diagnostic(
            "H107",
            f"{kind}: {decl.name} is an H-Anim {later.version} item ({later.note}), "
            "not part of 1.1",
            where,
            hint="remove it for a 1.1 humanoid, or declare the humanoid's later version",
        )
    note = f" ({later.note})" if later is not None else ""
    return Diagnostic(
        "H106",
        f"{kind}: {decl.name} is an extension field{note}, not H-Anim 1.1",
        where,
        hint="players that only know H-Anim 1.1 ignore it",
    )


def _location(spec: NodeType) -> Location | None:
    declaration = spec.declaration
    loc = getattr(declaration, "location", None)
    return loc if isinstance(loc, Location) else None


def _same_rotation(a: Any, b: Any) -> bool:
    """The same rotation, however written: ``0 1 0 0`` is ``0 0 1 0`` (no turn)."""
    try:
        angle_a, angle_b = float(a[3]), float(b[3])
    except (TypeError, ValueError, IndexError):
        return _same(a, b)
    still_a, still_b = math.sin(angle_a / 2) == 0, math.sin(angle_b / 2) == 0
    if still_a or still_b:
        return still_a and still_b
    return _same(a, b)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(
            np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(float(x) == float(y) for x, y in zip(a, b, strict=True))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)
