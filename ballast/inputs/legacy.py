"""The parameter file of BallastDEM 1.0, and the scene it describes.

Two layouts are read (those of the BallastDEM 1.0 parameter file, docs/legacy-inputs.md):

* ``KEY = value`` lines, one key per line, or several names with as many values
  (``XO YO ZO = 0 0 0``);
* a Fortran namelist: ``&group key=value, key=value ... /`` (also closed by ``&end``), where
  values may continue on later lines and pairs are separated by commas or white space.

Keys are case-insensitive; ``!`` and ``#`` start a comment; logicals are ``.true.``/``.false.``,
``T``/``F``, ``true``/``false``; reals may use Fortran exponents (``1.0d-3``). ``DMAX/D`` may be
spelled ``DMAX_D`` (the only spelling a namelist allows), likewise ``DMIN/D``; ``isearh`` (the
manual's spelling) is read as ``isearch`` and the manual's gloss "Reflection Coefficient" as
``eps``. Extension keys (`EXTENSION_KEYS`): ``BLOCKS`` (sphere, clump or bonded key blocks),
``NSPB``, ``BLOCKFILE``. The key table and what each key does are in docs/legacy-inputs.md.
"""
from __future__ import annotations

import os
import re

from ..errors import InputError
from ..scene import Scene
from ._common import parse_integer, parse_real, read_text, strip_comment
from .legacy_study_keys import (STUDY_KINDS, STUDY_SPEC, STUDY_WHY, check_study_value,
                                convert_study_token, is_list_key)

__all__ = ["LegacyParameters", "read_legacy_parameters", "read_legacy_parameters_string",
           "scene_from_legacy", "LEGACY_KEYS", "UNUSED_KEYS", "GENERATION_KEYS",
           "check_legacy_value", "canonical_key", "unused_legacy_keys", "origin",
           "EXTENSION_KEYS", "BLOCK_TYPES"]

# canonical name -> (kind, bounds); kinds: logical, int, real, bond (the letter P or C)
_SPEC = {
    "restart": ("logical", {}),
    "pattern": ("int", dict(lo=0)),
    "BOND_MODEL": ("bond", {}),
    "nstep": ("int", dict(lo=1)),
    "NFILL": ("int", dict(lo=0)),
    "NGROWTH": ("int", dict(lo=0)),
    "NPrint": ("int", dict(lo=1)),
    "isearch": ("int", dict(lo=1)),
    "icont": ("int", dict(lo=1)),
    "IPATTERN": ("int", dict(lo=0)),
    "DMAX/D": ("real", dict(lo=0.0, lo_open=True)),
    "DMIN/D": ("real", dict(lo=0.0, lo_open=True)),
    "cc": ("real", dict(lo=0.0, lo_open=True, hi=1.0)),
    "D": ("real", dict(lo=0.0, lo_open=True)),
    "dens": ("real", dict(lo=0.0, lo_open=True)),
    "YoungM": ("real", dict(lo=0.0, lo_open=True)),
    "rns": ("real", dict(lo=0.0)),
    "rzs": ("real", dict(lo=0.0)),
    "amu": ("real", dict(lo=0.0)),
    "eps": ("real", dict(lo=0.0, lo_open=True, hi=1.0)),
    "XO": ("real", {}),
    "YO": ("real", {}),
    "ZO": ("real", {}),
    "mxnb": ("int", dict(lo=1)),
    "MAXNB_W": ("int", dict(lo=1)),
    "GROWTH": ("real", dict(lo=0.0, lo_open=True)),
    "skin": ("real", dict(lo=1.0, lo_open=True)),
    "nu_Wall": ("real", dict(lo=0.0)),
    "eps_Wall": ("real", dict(lo=0.0, lo_open=True, hi=1.0)),
    "gz": ("real", {}),
    "ARF": ("real", dict(lo=0.0)),
    "RPBN": ("real", dict(lo=0.0, lo_open=True)),
    "BSTRENGTH": ("real", dict(lo=0.0, lo_open=True)),
    "TContact": ("int", dict(choices=(1, 2))),
    # extension keys (not in the manual): what the key blocks are and where restart reads them
    "BLOCKS": ("choice", dict(choices=("sphere", "clump", "bonded"))),
    "NSPB": ("int", dict(lo=2)),
    "BLOCKFILE": ("string", {}),
}
#: the kinds of key block (manual Figure 5.4: (a) inlaid = clumped, (b) bonded; spheres as the
#: plain case); ``inlaid`` is read as ``clump``
BLOCK_TYPES = ("sphere", "clump", "bonded")
_CHOICE_ALIASES = {"BLOCKS": {"inlaid": "clump", "clumped": "clump", "spheres": "sphere",
                              "agglomerate": "bonded"}}
_WHY = {  # what a bound means, for the messages
    "skin": "skin is the neighbour-grid cell size in particle diameters, so it must exceed 1",
    "TContact": "1 selects the linear spring-dashpot law, 2 Hertz-Mindlin",
    "cc": "cc is a volume concentration",
    "eps": "a restitution coefficient lies in (0, 1]",
    "eps_Wall": "a restitution coefficient lies in (0, 1]",
}

#: keys this program adds to the manual's (docs/legacy-inputs.md): ``BLOCKS`` (sphere, clump or
#: bonded key blocks), ``NSPB`` (member spheres per block), ``BLOCKFILE`` (the block file that
#: ``restart = .true.`` reads)
EXTENSION_KEYS = ("BLOCKS", "NSPB", "BLOCKFILE")
#: every key of the manual's parameter file, canonical spelling, in the manual's order
LEGACY_KEYS = tuple(k for k in _SPEC if k not in EXTENSION_KEYS)
# the loading-test keys (TEST = cyclic | sand | crushing, LOAD_MEAN, ...) are read like the
# manual's: ballast/inputs/legacy_study_keys.py, ballast/inputs/legacy_study.py
_SPEC.update(STUDY_SPEC)
_WHY.update(STUDY_WHY)
#: keys kept in ``scene.legacy`` whose physics is not used by the solver (``mxnb``: the contact
#: lists grow as needed). BOND_MODEL, RPBN and BSTRENGTH make the bonds of ``BLOCKS = bonded``
#: and set the bond defaults of the agglomerates added to the scene in Python
#: (ballast.bonds.legacy_bond_settings, docs/bonds.md); for a bed of spheres or clumps they
#: are listed in ``scene.unused_keys`` too (`unused_legacy_keys`). MAXNB_W sets the
#: wall-contact slots per sphere.
UNUSED_KEYS = ("mxnb",)
#: the keys that make bonds: unused unless ``BLOCKS = bonded``
BOND_KEYS = ("BOND_MODEL", "RPBN", "BSTRENGTH")
#: keys that say how the key blocks are made: `ballast run` generates them from these when the
#: scene has no particles (ballast.scenes.legacy_specimen); a TOML scene lists its particles,
#: so there they are kept but not used
GENERATION_KEYS = ("restart", "pattern", "NFILL", "NGROWTH", "IPATTERN", "DMAX/D", "DMIN/D",
                   "cc", "D", "XO", "YO", "ZO", "GROWTH", "BLOCKS", "NSPB", "BLOCKFILE")
#: generation keys that a block file read by ``restart = .true.`` makes unused
PACKING_KEYS = ("pattern", "NFILL", "NGROWTH", "IPATTERN", "DMAX/D", "DMIN/D", "cc", "GROWTH",
                "NSPB")
#: the most wall contacts of one sphere the core holds (ext/: nslot <= 16)
MAX_WALL_SLOTS = 16
#: keys the mapping onto a Scene cannot do without
REQUIRED_KEYS = ("dens", "YoungM", "rns", "rzs", "amu", "eps", "nu_Wall", "eps_Wall", "gz",
                 "TContact")

_ALIASES = {k.lower(): k for k in _SPEC}
# the manual's spellings and glosses (docs/legacy-inputs.md, "Spellings"): "Reflection
# Coefficient" glosses the restitution coefficient (回弹系数), the word the manual uses for eps
_ALIASES.update({"dmax_d": "DMAX/D", "dmin_d": "DMIN/D", "isearh": "isearch",
                 "reflection_coefficient": "eps", "reflectioncoefficient": "eps",
                 "block_file": "BLOCKFILE"})
# a gloss of two words, and the full-width comma of the manual's "XO，YO，ZO"
_GLOSS = re.compile(r"\breflection\s+coefficient\b", re.IGNORECASE)

_TRUE = {".true.", ".t.", "t", "true"}
_FALSE = {".false.", ".f.", "f", "false"}


def canonical_key(name):
    """The canonical spelling of a parameter-file key (case-insensitive), or None."""
    return _ALIASES.get(str(name).strip().lower())


def _allowed():
    return ", ".join(LEGACY_KEYS) + "; or a loading-test key: " + ", ".join(STUDY_SPEC)


#: the magnitude kind (`ballast.materials.MAGNITUDES`) of the keys that carry a unit
_MAGNITUDE = {"D": "length", "dens": "density", "YoungM": "modulus", "XO": "coordinate",
              "YO": "coordinate", "ZO": "coordinate", "gz": "acceleration",
              "BSTRENGTH": "modulus", "amu": "ratio", "rns": "ratio", "rzs": "ratio",
              "nu_Wall": "ratio", "ARF": "ratio", "DMAX/D": "ratio", "DMIN/D": "ratio",
              "GROWTH": "ratio", "skin": "ratio"}


def _check_bounds(key, v, file, line):
    kind, b = _SPEC[key]
    from ..materials import _finite, _integer
    if key in _MAGNITUDE and isinstance(v, float):
        _finite(v, key, kind=_MAGNITUDE[key], file=file, line=line)
    if isinstance(v, int) and not isinstance(v, bool):
        _integer(v, key, "seed" if key == "SEED" else "count", file=file, line=line)
    if "choices" in b and v not in b["choices"]:
        raise InputError(f"expected one of {', '.join(map(str, b['choices']))}, got {v!r} "
                         f"({_WHY.get(key, '')})", file, line, key)
    lo, hi = b.get("lo"), b.get("hi")
    bad = ((lo is not None and (v < lo or (b.get("lo_open") and v == lo)))
           or (hi is not None and (v > hi or (b.get("hi_open") and v == hi))))
    if bad:
        lo_s = "" if lo is None else f"{'>' if b.get('lo_open') else '>='} {lo:g}"
        hi_s = "" if hi is None else f"{'<' if b.get('hi_open') else '<='} {hi:g}"
        why = f" ({_WHY[key]})" if key in _WHY else ""
        raise InputError(f"expected a value {' and '.join(s for s in (lo_s, hi_s) if s)}, "
                         f"got {v!r}{why}", file, line, key)
    return v


def _convert_token(key, token, file, line):
    """The value of ``key`` from one text token of a parameter file."""
    kind = _SPEC[key][0]
    if kind in STUDY_KINDS:
        return convert_study_token(key, token, file, line, _check_bounds)
    quoted = len(token) >= 2 and token[0] in "'\"" and token[-1] == token[0]
    bare = token[1:-1].strip() if quoted else token
    if kind == "string":
        if not bare:
            raise InputError("expected a file name, got an empty string", file, line, key)
        return bare
    if kind == "choice":
        return _choice(key, bare, file, line)
    if kind == "bond":
        letter = bare.upper()
        if letter not in ("P", "C"):
            raise InputError(f"expected P (parallel bond) or C (contact bond), got {token!r}",
                             file, line, key)
        return letter
    if quoted:
        expected = {"logical": "a logical", "int": "an integer"}.get(kind, "a number")
        raise InputError(f"expected {expected}, got the string {token}", file, line, key)
    if kind == "logical":
        low = bare.lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise InputError(f"expected a logical (.true., .false., T, F, true, false), got "
                         f"{token!r}", file, line, key)
    if kind == "int":
        return _check_bounds(key, parse_integer(bare, file, line, key), file, line)
    return _check_bounds(key, parse_real(bare, file, line, key), file, line)


def _choice(key, word, file, line):
    low = str(word).strip().lower()
    low = _CHOICE_ALIASES.get(key, {}).get(low, low)
    choices = _SPEC[key][1]["choices"]
    if low not in choices:
        raise InputError(f"expected one of {', '.join(choices)}, got {word!r}", file, line, key)
    return low


def check_legacy_value(key, value, file=None, line=None):
    """Validate a Python value for a legacy key (used for the ``[legacy]`` table of a scene
    file); ``key`` must be canonical. Returns the value (reals as float)."""
    kind = _SPEC[key][0]
    if kind in STUDY_KINDS:
        return check_study_value(key, value, file, line, _check_bounds)
    if kind in ("string", "choice"):
        if not isinstance(value, str) or not value.strip():
            raise InputError(f"expected a string, got {value!r}", file, line, key)
        return value.strip() if kind == "string" else _choice(key, value, file, line)
    if kind == "logical":
        if not isinstance(value, bool):
            raise InputError(f"expected true or false, got {value!r}", file, line, key)
        return value
    if kind == "bond":
        if not isinstance(value, str) or value.upper() not in ("P", "C"):
            raise InputError(f"expected \"P\" (parallel bond) or \"C\" (contact bond), got "
                             f"{value!r}", file, line, key)
        return value.upper()
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"expected an integer, got {value!r}", file, line, key)
        return _check_bounds(key, value, file, line)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"expected a number, got {value!r}", file, line, key)
    v = float(value)
    if v != v or v in (float("inf"), float("-inf")):
        raise InputError(f"expected a finite number, got {value!r}", file, line, key)
    return _check_bounds(key, v, file, line)


class LegacyParameters(dict):
    """The keys of a parameter file (canonical spelling -> value), in file order.

    Attributes
    ----------
    file : str
        Where they were read from.
    lines : dict
        Canonical key -> 1-based line number of the key in ``file``.
    layout : str
        ``"lines"`` (``KEY = value``) or ``"namelist"``.
    """

    def __init__(self, file="<string>", layout="lines"):
        super().__init__()
        self.file, self.layout, self.lines = file, layout, {}

    def _set(self, name, token, line):
        key = canonical_key(name)
        if key is None:
            raise InputError(f"unknown key {name!r} (expected one of: {_allowed()})",
                             self.file, line, name)
        if key in self:
            raise InputError(f"key {key!r} is given twice (first on line {self.lines[key]})",
                             self.file, line, key)
        self[key] = _convert_token(key, token, self.file, line)
        self.lines[key] = line


# ------------------------------------------------------------------------ KEY = value lines
def _split_values(text):
    """Tokens of a value list: separated by white space or commas, quotes kept together."""
    out, i, n = [], 0, len(text)
    while i < n:
        ch = text[i]
        if ch.isspace() or ch == ",":
            i += 1
        elif ch in "'\"":
            j = text.find(ch, i + 1)
            if j < 0:
                return None  # unterminated string
            out.append(text[i:j + 1])
            i = j + 1
        else:
            j = i
            while j < n and not (text[j].isspace() or text[j] == ","):
                j += 1
            out.append(text[i:j])
            i = j
    return out


def _read_lines(text, source):
    params = LegacyParameters(source, "lines")
    for no, raw in enumerate(text.splitlines(), start=1):
        content = strip_comment(raw, "!#").strip()
        if not content:
            continue
        content = content.replace("\uff0c", ",")
        eq = strip_comment(content, "=")
        if len(eq) == len(content):
            word = content.split()[0]
            raise InputError(f"expected 'KEY = value', found no '=' in {content!r}", source, no,
                             word)
        names = _GLOSS.sub("Reflection_Coefficient", eq).replace(",", " ").split()
        values = _split_values(content[len(eq) + 1:])
        if not names:
            raise InputError("expected a key before '='", source, no, None)
        if values is None:
            raise InputError("a quoted value is not closed on its line", source, no, names[0])
        for name in names:   # unknown keys first: they explain a count mismatch better
            if canonical_key(name) is None:
                raise InputError(f"unknown key {name!r} (expected one of: {_allowed()})",
                                 source, no, name)
        if not values:
            raise InputError("no value after '='", source, no, canonical_key(names[0]))
        if len(names) == 1 and is_list_key(canonical_key(names[0])):
            values = [" ".join(values)]
        if len(values) != len(names):
            what = (f"{len(names)} keys ({' '.join(names)}) need {len(names)} values"
                    if len(names) > 1 else "expected one value")
            raise InputError(f"{what}, got {len(values)}: {' '.join(values)}", source, no,
                             canonical_key(names[0]))
        for name, tok in zip(names, values):
            params._set(name, tok, no)
    return params


# ---------------------------------------------------------------------------- namelist
_NAMELIST_TOKEN = re.compile(r"""
    (?P<space>[ \t\r\f\v,]+)
  | (?P<newline>\n)
  | (?P<comment>[!\#][^\n]*)
  | (?P<end>/|[&$]end\b)
  | (?P<group>[&$][A-Za-z_][A-Za-z0-9_]*)
  | (?P<eq>=)
  | (?P<str>'(?:[^'\n]|'')*'|"(?:[^"\n]|"")*")
  | (?P<word>(?:dmax|dmin)/d\b|[^\s,=/!\#&$'"]+)
""", re.VERBOSE | re.IGNORECASE)


def _tokens(text, source):
    line, pos = 1, 0
    while pos < len(text):
        m = _NAMELIST_TOKEN.match(text, pos)
        if m is None:
            ch = text[pos]
            if ch in "'\"":
                raise InputError("a quoted string is not closed on its line", source, line, None)
            raise InputError(f"unexpected character {ch!r}", source, line, None)
        kind = m.lastgroup
        if kind == "newline":
            line += 1
        elif kind not in ("space", "comment"):
            yield kind, m.group(), line
        pos = m.end()


def _read_namelist(text, source):
    params = LegacyParameters(source, "namelist")
    toks = list(_tokens(text, source))
    i = 0
    while i < len(toks):
        kind, word, line = toks[i]
        if kind != "group":
            raise InputError(f"expected a namelist group '&name', got {word!r}", source, line,
                             word if kind == "word" else None)
        group, group_line = word, line
        j = i + 1
        while j < len(toks) and toks[j][0] not in ("end", "group"):
            j += 1
        if j == len(toks) or toks[j][0] == "group":
            raise InputError(f"namelist group {group!r} opened on line {group_line} is not "
                             f"closed with '/'", source,
                             toks[j][2] if j < len(toks) else toks[-1][2], group)
        _assignments(toks[i + 1:j], params, source, group, group_line)
        i = j + 1
    return params


def _assignments(body, params, source, group, group_line):
    """Split the tokens of one group into ``key = value ...`` assignments."""
    eqs = [k for k, t in enumerate(body) if t[0] == "eq"]
    if not eqs:
        if body:
            raise InputError(f"expected key=value in group {group!r}, got {body[0][1]!r}",
                             source, body[0][2], group)
        return
    starts = []        # (first key token, eq position, key names) for each assignment
    for p in eqs:
        if p == 0 or body[p - 1][0] != "word":
            raise InputError(f"expected a key before '=' in group {group!r}", source,
                             body[p][2], group)
        names = [body[p - 1]]
        if (p >= 3 and all(t[0] == "word" for t in body[p - 3:p])
                and [canonical_key(t[1]) for t in body[p - 3:p]] == ["XO", "YO", "ZO"]):
            names = list(body[p - 3:p])
        starts.append((p - len(names), p, names))
    if starts[0][0] > 0:
        t = body[0]
        raise InputError(f"value {t[1]!r} comes before any key in group {group!r}", source,
                         t[2], group)
    for n, (first, p, names) in enumerate(starts):
        stop = starts[n + 1][0] if n + 1 < len(starts) else len(body)
        if n + 1 < len(starts) and stop <= p:
            raise InputError("expected a value after '='", source, body[p][2],
                             canonical_key(names[0][1]) or names[0][1])
        values = body[p + 1:stop]
        for _, name, line in names:
            if canonical_key(name) is None:
                raise InputError(f"unknown key {name!r} (expected one of: {_allowed()})",
                                 source, line, name)
        key0, line0 = canonical_key(names[0][1]), names[0][2]
        if not values:
            raise InputError("no value after '='", source, line0, key0)
        if len(names) == 1 and is_list_key(key0):
            values = [("word", " ".join(v[1] for v in values), values[0][2])]
        if len(values) != len(names):
            listed = " ".join(v[1] for v in values)
            raise InputError(f"expected {len(names)} value{'s' if len(names) > 1 else ''}, got "
                             f"{len(values)}: {listed}", source, line0, key0)
        for (_, name, line), (_, tok, vline) in zip(names, values):
            key = canonical_key(name)
            if key in params:
                raise InputError(f"key {key!r} is given twice (first on line "
                                 f"{params.lines[key]})", source, line, key)
            params[key] = _convert_token(key, tok, source, vline)
            params.lines[key] = line


# ------------------------------------------------------------------------------- public
def read_legacy_parameters_string(text, source="<string>"):
    """Parse the text of a parameter file (either layout); see `read_legacy_parameters`."""
    first = ""
    for raw in text.splitlines():
        first = strip_comment(raw, "!#").strip()
        if first:
            break
    reader = _read_namelist if first.startswith(("&", "$")) else _read_lines
    params = reader(text, source)
    if "DMAX/D" in params and "DMIN/D" in params and params["DMIN/D"] > params["DMAX/D"]:
        raise InputError(f"DMIN/D = {params['DMIN/D']:g} exceeds DMAX/D = "
                         f"{params['DMAX/D']:g}", source, params.lines["DMIN/D"], "DMIN/D")
    return params


def read_legacy_parameters(path):
    """Read a BallastDEM 1.0 parameter file.

    Returns
    -------
    LegacyParameters
        A dict of canonical key -> value (bool, int, float, or "P"/"C" for BOND_MODEL) in file
        order; ``.lines`` maps each key to its line, ``.file`` names the file and ``.layout``
        tells which layout it used.
    """
    text = read_text(path, "parameter file", field="file")
    return read_legacy_parameters_string(text, source=str(path))


# material property -> legacy key, for the two materials the mapping creates
_BALLAST = {"density": "dens", "youngs_modulus": "YoungM", "stiffness_ratio": "rns",
            "damping_ratio": "rzs", "friction": "amu", "restitution": "eps",
            "rolling_friction": "ARF"}
_WALL = dict(_BALLAST, friction="nu_Wall", restitution="eps_Wall")
_SCENE = {"gravity": "gz", "skin": "skin", "contact_law": "TContact"}


def unused_legacy_keys(p):
    """The keys of ``p`` (a parameter dict) that change nothing in a run of its scene: ``mxnb``
    always; the bond keys unless ``BLOCKS = bonded``; ``NSPB`` for spheres; ``BLOCKFILE``
    unless ``restart = .true.``; the packing keys when ``restart = .true.`` reads the blocks
    from a file (docs/legacy-inputs.md, the key table)."""
    blocks = p.get("BLOCKS", "sphere")
    out = set(UNUSED_KEYS)
    if blocks != "bonded":
        out.update(BOND_KEYS)
    if blocks == "sphere":
        out.add("NSPB")
    if p.get("restart", False):
        out.update(PACKING_KEYS)
    else:
        out.add("BLOCKFILE")
    return [k for k in p if k in out]


def origin(p):
    """The origin ``(XO, YO, ZO)`` [m] of a parameter dict (absent keys: 0)."""
    return tuple(float(p.get(k, 0.0)) for k in ("XO", "YO", "ZO"))


def scene_from_legacy(parameter_file, structure_file=None):
    """Build a `Scene` from a BallastDEM 1.0 parameter file and optional structure file.

    ``parameter_file`` is a path or a `LegacyParameters`. The mapping (docs/legacy-inputs.md):
    materials ``"ballast"`` and ``"wall"``, gravity ``(0, 0, gz)`` (a warning when it points
    away from the floor, gz > 0), the contact law from ``TContact``, the Verlet skin
    ``(skin - 1) D``, and ``run_settings`` steps, frames, icont and isearch. Every value is
    also kept in ``scene.legacy`` (their lines in ``scene.legacy_lines``); the keys that change
    nothing are listed in ``scene.unused_keys`` (`unused_legacy_keys`). The structure file
    becomes the mesh wall ``"structure"`` of material ``"wall"``, its nodes moved by the origin
    ``XO YO ZO`` (the coordinates of the structure and block files are relative to it).
    """
    p = (parameter_file if isinstance(parameter_file, LegacyParameters)
         else read_legacy_parameters(parameter_file))
    f = p.file
    for key in REQUIRED_KEYS:
        if key not in p:
            raise InputError(f"required key {key!r} is missing (the scene needs it: see "
                             f"docs/legacy-inputs.md)", f, None, key)

    def relocate(exc, table):
        fld = str(exc.field).rsplit(".", 1)[-1]
        key = table.get(fld, fld)
        return InputError(exc.reason, f, p.lines.get(key), key)

    skin = None
    if "skin" in p:
        if "D" not in p:
            raise InputError("skin is given in particle diameters: the key D is needed to turn "
                             "it into a length", f, p.lines["skin"], "skin")
        skin = (p["skin"] - 1.0) * p["D"]
    if p["gz"] > 0:
        import warnings
        warnings.warn(str(InputError(
            f"gz = {p['gz']:g} points gravity up, away from the floor (z is up: the bed "
            "lies on the lowest face of the structure); the particles will rise (the usual "
            "value is -9.81)", f, p.lines.get("gz"), "gz")), UserWarning, stacklevel=2)
    try:
        scene = Scene(gravity=(0.0, 0.0, p["gz"]),
                      contact_law={1: "linear", 2: "hertz"}[p["TContact"]], skin=skin)
    except InputError as exc:
        raise relocate(exc, _SCENE) from None

    for name, table in (("ballast", _BALLAST), ("wall", _WALL)):
        props = {prop: p[key] for prop, key in table.items() if key in p}
        try:
            scene.add_material(name, **props)
        except InputError as exc:
            raise relocate(exc, table) from None

    for setting, key in (("steps", "nstep"), ("frames", "NPrint"), ("icont", "icont"),
                         ("isearch", "isearch")):
        if key in p:
            scene.run_settings[setting] = p[key]
    if "MAXNB_W" in p:
        if p["MAXNB_W"] > MAX_WALL_SLOTS:
            raise InputError(f"MAXNB_W = {p['MAXNB_W']}: at most {MAX_WALL_SLOTS} wall contacts "
                             "per particle are supported", f, p.lines.get("MAXNB_W"), "MAXNB_W")
        scene.run_settings["wall_slots"] = p["MAXNB_W"]
    scene.legacy = dict(p)
    scene.legacy_file = f
    scene.legacy_lines = dict(p.lines)
    scene.unused_keys = unused_legacy_keys(p)

    if structure_file is not None:
        import numpy as np

        from .structure import read_structure
        v, t = read_structure(os.fspath(structure_file))
        o = origin(p)
        if any(o):
            v = np.asarray(v, float) + np.asarray(o)
        scene.add_mesh(v, t, material="wall", name="structure")
    return scene
