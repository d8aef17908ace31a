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


def parse_real(token, file, line, field, what="a number"):
    """A finite real number from a text token (Fortran ``d``/``q`` exponents allowed)."""
    t = token.strip()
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
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise InputError(f"cannot read {what} {str(path)!r}: {exc.strerror}", *where) from None
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        bad_line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{what} is not UTF-8 text (byte {exc.start} cannot be decoded)",
                         str(path), bad_line, field) from None
