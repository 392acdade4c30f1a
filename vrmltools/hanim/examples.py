"""An example for every H1xx code, as data, and ``docs/hanim.md`` generated from them.

Each example is a list of text edits ``(old, new)`` on the conformant LOA-1 figure of
:func:`vrmltools.hanim.figure.figure_text` (every occurrence of ``old`` is replaced); the
tests apply them and check the code is reported.  Codes whose input is not a small edit
have an empty list and a description in the code table.
"""

from __future__ import annotations

from vrmltools.codes import CODES

Edit = tuple[str, str]

_ULIMIT = "exposedField MFFloat ulimit [ ]"
_JOINTS_ITEM = "exposedField MFNode joints [ ]"
_HAND = 'Segment { name "l_hand" }'

EXAMPLES: dict[str, list[Edit]] = {
    "H100": [],
    "H101": [("exposedField MFFloat stiffness [ 0 0 0 ]", "exposedField SFVec3f stiffness 0 0 0")],
    "H102": [("exposedField SFVec3f centerOfMass", "field SFVec3f centerOfMass")],
    "H103": [('exposedField SFString version "1.1"', 'exposedField SFString version "1.0"')],
    "H104": [
        (f'{_JOINTS_ITEM}\n  exposedField SFString name ""', _JOINTS_ITEM),
        ('  name "synthetic"\n', ""),
    ],
    "H105": [(f"{_ULIMIT}\n", "")],
    "H106": [(_ULIMIT, f'{_ULIMIT}\n  exposedField SFString jointType ""')],
    "H107": [(_ULIMIT, f"{_ULIMIT}\n  exposedField MFInt32 skinCoordIndex [ ]")],
    "H108": [("humanoidBody", "skeleton")],
    "H109": [("PROTO Site [", "PROTO Marker ["), ("Site {", "Marker {")],
    "H110": [('  version "1.1"\n', '  version "1.0"\n')],
    "H111": [('info [ "authorName=vrmltools tests" "copyright=none" ]', 'info [ "by hand" ]')],
    "H120": [('name "HumanoidRoot"', 'name "Root"')],
    "H121": [('name "l_elbow"', 'name "l_elbo"')],
    "H122": [('name "l_wrist"', 'name "antenna"')],
    "H123": [('{ name "l_wrist" center', "{ center")],
    "H124": [('name "r_wrist"', 'name "l_wrist"')],
    "H125": [('Segment { name "l_thigh"', 'Segment { name "L_Thigh"')],
    "H126": [('Segment { name "l_thigh"', 'Segment { name "tail"')],
    "H127": [('name "crotch"', 'name "crotch_pt"')],
    "H128": [('name "crotch"', 'name "antenna"')],
    "H130": [('name "l_knee"', 'name "r_knee"')],
    "H131": [("  humanoidBody [\n", '  humanoidBody [\n    Joint { name "tail" }\n')],
    "H132": [(_HAND, 'Segment { name "l_hand" children Joint { name "l_thumb1" } }')],
    "H133": [('Segment { name "l_hand"', 'Segment { name "l_forearm"')],
    "H134": [(_HAND, f'{_HAND} Site {{ name "l_dactylion" }}')],
    "H135": [(_HAND, f'{_HAND} Displacer {{ name "l_hand_feature" }}')],
    "H136": [(_HAND, f"{_HAND} USE hanim_l_ankle")],
    "H137": [(_HAND, f"Transform {{ children {_HAND} }}")],
    "H140": [("joints [ USE hanim_HumanoidRoot ", "joints [ ")],
    "H141": [("segments [ USE hanim_sacrum ", "segments [ ")],
    "H142": [("sites [ USE hanim_crotch ]", "sites [ ]")],
    "H143": [("  joints [ USE", "  joints [ USE hanim_sacrum USE")],
    "H144": [],
    "H145": [("  joints [ USE", "  joints [ USE hanim_HumanoidRoot USE")],
    "H150": [("DEF hanim_l_elbow ", "DEF L_ELBOW "), ("USE hanim_l_elbow ", "USE L_ELBOW ")],
    "H160": [('name "l_elbow" center 0.29 1.4 0', 'name "l_elbow" center 0.29 1e999 0')],
    "H161": [('name "l_hip" center 0.1 0.9 0', 'name "l_hip" center -0.2 0.9 0')],
    "H162": [('name "l_knee" center 0.1 0.78 0', 'name "l_knee" center 0.1 1.2 0')],
    "H163": [('name "l_knee" center', 'name "l_knee" stiffness [ 5 ] center')],
}


def apply(text: str, edits: list[Edit]) -> str:
    """``text`` with each edit applied; an edit that matches nothing is a bug."""
    for old, new in edits:
        if old not in text:
            raise ValueError(f"example edit does not match the figure: {old!r}")
        text = text.replace(old, new)
    return text


_INTRO = """\
# H-Anim 1.1 checks: `vrmltools hanim`

Generated from `vrmltools/codes.py` and `vrmltools/hanim/examples.py`
(`vrmltools.hanim.examples.markdown()`); do not edit.

```sh
vrmltools hanim IN... [--json] [--strict] [--version 1.1]
```

Finds every humanoid in each file (IN may be a folder) and checks it against H-Anim 1.1.
Library: `vrmltools.hanim.check_humanoids(scene) -> HanimReport`.

- **Discovery is by interface**, not by PROTO name: a Humanoid is any PROTO or EXTERNPROTO
  whose interface has `joints` and a body (`humanoidBody`, or the 200x `skeleton`); a Joint
  has `children` and joint limits (`llimit`, `ulimit`, `limitOrientation`, `stiffness`) or
  skinning fields; a Segment has `children` and mass properties; a Displacer has
  `coordIndex` and `displacements`; a Site is a named Transform-like interface of Site items.
  Only parts reached from the Humanoid's body count.
- **Reported per humanoid**: name, DEF, the `version` field, the H-Anim version its PROTO
  interfaces look like (1.1, 200x or 2.0), joints and the Level of Articulation reached,
  segments, sites, displacers, viewpoints, and the ROUTEs that drive each joint (field and
  the sending node's type, e.g. `rotation by OrientationInterpolator`).
- **Level of Articulation** (LOA) is cumulative, from the joint table
  (`vrmltools/spec/hanim_1_1_joints.tsv`): LOA 0 is HumanoidRoot, LOA 1 adds 17 joints,
  LOA 2 reaches 71, LOA 3 all 94. The five face joints that only some 1.1 sources list
  (eyelids, eyebrows, temporomandibular) are not needed for LOA 3. The spec files give no
  LOA 4; a figure without HumanoidRoot reaches none.
- **Versions**: items that arrive with 200x / ISO 19774 (`skeleton`, `skin*`,
  `Displacer.weight`...) are H107 warnings, a body in `skeleton` instead of `humanoidBody`
  is H108. A 1.0 interface cannot be told from 1.1 by its items (the facts sheet has no 1.0
  interface table): a `version "1.0"` field gives H110, a figure rooted at `sacroiliac` H120
  with a 1.0 hint. Site names ending `_pt` / `_view` are 200x spellings (H127).
- **Hierarchy**: the nearest standard Joint above a joint in the file must be its nearest
  standard ancestor that the figure has (so omitted intermediate joints may be skipped;
  reversed or crossed branches, or skipping a joint the figure has, may not). Joint
  centres are rest positions in the humanoid's frame (+Y up, facing +Z, left toward +X),
  as H-Anim 1.1 defines them; figures whose centres are all equal are not judged.
- **X3D input**: X3D's own H-Anim nodes (`HAnimHumanoid`, `HAnimJoint`..., as `x3d --hanim
  x3d` writes them) are read as instances of the H-Anim 1.1 PROTOs (`docs/x3d.md`) and
  checked as such; a 19774:2019 humanoid (version `"2.0"`) gets H110.
- **Not done**: Inline'd humanoids are not followed; Displacer names (`_feature`,
  `_action`, `_config`) and Site-to-Segment pairing are not checked (the facts sheet marks
  both unverified for 1.1).
- **Exit codes**: 0 every humanoid conforms (warnings allowed), 1 an error (or, with
  `--strict`, a warning) or an unreadable file, 2 usage. `--json` prints one object.

Every example below is an edit of the conformant LOA-1 figure that
`vrmltools.hanim.figure.figure_text(1)` writes; the tests apply each one and check the code.

| code | severity | meaning | example |
| --- | --- | --- | --- |
"""


def markdown() -> str:
    """docs/hanim.md."""
    rows = []
    for code in (c for c in CODES.values() if c.code.startswith("H")):
        edits = EXAMPLES[code.code]
        example = "; ".join(f"`{_one_line(a)}` → `{_one_line(b)}`" for a, b in edits)
        rows.append(f"| {code.code} | {code.severity} | {code.title} | {example or code.example} |")
    return _INTRO + "\n".join(rows) + "\n"


def _one_line(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|") or "(nothing)"
