"""Small helpers shared by the text readers: numbers with Fortran exponents, comments, files."""
from __future__ import annotations

import math
import os
import re

from ..errors import InputError

# A real number as Fortran and C write it: 1, -2.5, .5, 3., 1e-3, 1.0d-3, 2.5D+02, 1q0
_REAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdDqQ][+-]?\d+)?\Z")
_INT = re.compile(r"[+-]?\d+\Z")
_NONFINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity",
              "-infinity", "nan(q)", "nanq"}


def shown(token, width=40):
    """A token as an error message quotes it: at most ``width`` characters."""
    t = repr(token)
    return t if len(t) <= width else f"{t[:width - 12]}...' ({len(token)} characters)"


def parse_real(token, file, line, field, what="a number"):
    """A finite real number from a text token (Fortran ``d``/``q`` exponents allowed)."""
    t = token.strip()
    if len(t) > 100:
        raise InputError(f"could not read {shown(t)} as {what}", file, line, field)
    if t.lower() in _NONFINITE:
        raise InputError(f"expected a finite number, got {t!r}", file, line, field)
    if not _REAL.match(t):
        raise InputError(f"could not read {t!r} as {what}", file, line, field)
    v = float(re.sub(r"[dDqQ]", "e", t))
    if not math.isfinite(v):
        raise InputError(f"{t!r} is out of the range of a double-precision number", file,
                         line, field)
    return v


def parse_integer(token, file, line, field):
    """An integer from a text token; a real number (``1.0``, ``1e3``) is an error."""
    t = token.strip()
    if len(t) > 30:          # more digits than a 64-bit integer has
        raise InputError(f"could not read {shown(t)} as an integer", file, line, field)
    if _INT.match(t):
        return int(t)
    if _REAL.match(t) or t.lower() in _NONFINITE:
        raise InputError(f"expected an integer, got the real number {t!r}", file, line, field)
    raise InputError(f"could not read {t!r} as an integer", file, line, field)


def strip_comment(text, markers="#"):
    """Drop everything from the first comment marker that is outside quotes."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch in markers:
            return text[:i]
    return text


def read_text(path, what="file", file=None, line=None, field=None):
    """The text of ``path``; a missing or unreadable file is an `InputError`.

    ``file``/``line``/``field`` locate the reference to ``path`` (e.g. the key of a scene file
    that names it); without them the error names ``path`` itself.
    """
    where = (file, line, field) if file is not None else (str(path), None, field)
    if not os.path.exists(path):
        raise InputError(f"{what} {str(path)!r} not found", *where)
    if os.path.isdir(path):
        raise InputError(f"{what} {str(path)!r} is a directory, expected a file", *where)
    refuse_special(path, what, where)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_TEXT + 1)
    except OSError as exc:
        raise InputError(f"cannot read {what} {str(path)!r}: {exc.strerror}", *where) from None
    if len(raw) > MAX_TEXT:
        raise InputError(f"{what} {str(path)!r} is larger than {MAX_TEXT >> 20} MiB: not an "
                         f"input text file", *where)
    nul = raw.find(b"\0")
    if nul >= 0:
        bad_line = raw.count(b"\n", 0, nul) + 1
        raise InputError(f"{what} holds a NUL byte (byte {nul}): a binary file, not text",
                         str(path), bad_line, field or "file")
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        bad_line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{what} is not UTF-8 text (byte {exc.start} cannot be decoded)",
                         str(path), bad_line, field or "file") from None


#: the largest input text file read [bytes]: a scene of a million spheres is about 100 MiB
MAX_TEXT = 1 << 30


def refuse_special(path, what="file", where=None):
    """Refuse a path that is not a regular file (a FIFO, a device, a socket): opening one
    for reading blocks, or reads without end."""
    import stat
    where = where or (str(path), None, "file")
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else
                "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise InputError(f"{what} {str(path)!r} is {kind}, expected a regular file", *where)


def confined_path(name, base_dir, file=None, line=None, field=None, what="an output path"):
    """``name`` (an output or cache path written in an input file) joined to ``base_dir``, the
    folder of that file. A file may write only below its own folder: an absolute path, a
    ``~`` path or one with a ``..`` part is refused (docs/security.md); give such a path on
    the command line instead."""
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"expected {what} (a non-empty string), got {name!r}", file, line,
                         field)
    parts = name.replace("\\", "/").split("/")
    if os.path.isabs(name) or name.startswith("~") or ".." in parts:
        raise InputError(f"{what} {name!r} leaves the folder of the file that names it: a "
                         f"file may only name paths below its own folder (no absolute path, "
                         f"no '~', no '..'); give this path on the command line instead",
                         file, line, field)
    return os.path.join(base_dir, name)
