"""Line numbers of the keys and array elements of a TOML document.

`tomllib` returns plain data without positions, so a semantic error ("the 3rd ``[[spheres]]``
block has a negative radius") needs another pass to find where that value was written. This
scanner walks the text once, the way a TOML parser does (headers, dotted and quoted keys,
strings of all four kinds, arrays and inline tables across lines, comments), and records the
line of every key path. Paths are tuples; an array-of-tables entry or an array element is an
integer index, so the radius of the third sphere block is ``("spheres", 2, "radius")`` and the
fifth centre in it is ``("spheres", 2, "center", 4)``.

The text is assumed to be valid TOML (it is only scanned after `tomllib` accepted it).
"""
from __future__ import annotations

import re
import tomllib

__all__ = ["TomlLocator"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_SCALAR_END = re.compile(r"[,\]}#\n]")
_BLANK = re.compile(r"[ \t\r]*")
_BLANK_NL = re.compile(r"(?:[ \t\r\n]|#[^\n]*)*")


class TomlLocator:
    """Maps key paths of a TOML text to 1-based line numbers.

    >>> loc = TomlLocator('[[spheres]]\\nr = 1.0\\n[[spheres]]\\nr = [\\n 1,\\n 2,\\n]\\n')
    >>> loc.locate(("spheres", 1, "r")), loc.locate(("spheres", 1, "r", 1))
    (4, 6)
    """

    def __init__(self, text):
        self.text = text
        self.lines = {}
        self._i, self._line = 0, 1
        self._scan()

    # ---------------------------------------------------------------------------- lookup
    def locate(self, path):
        """Line of ``path``; for a path that was not written, the nearest enclosing one (or,
        for an implicit table, its first key). None if nothing matches."""
        path = tuple(path)
        if path in self.lines:
            return self.lines[path]
        below = [ln for p, ln in self.lines.items() if p[:len(path)] == path]
        if below:
            return min(below)
        for n in range(len(path) - 1, 0, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return None

    # --------------------------------------------------------------------------- scanner
    def _peek(self, k=0):
        j = self._i + k
        return self.text[j] if j < len(self.text) else ""

    def _skip_blank(self, newlines=False):
        """Skip spaces and tabs (and newlines and comments when ``newlines``)."""
        m = (_BLANK_NL if newlines else _BLANK).match(self.text, self._i)
        self._line += self.text.count("\n", m.start(), m.end()) if newlines else 0
        self._i = m.end()

    def _skip_comment(self):
        j = self.text.find("\n", self._i)
        self._i = len(self.text) if j < 0 else j

    def _scan(self):
        t = self.text
        table = ()
        aot_count = {}
        while self._i < len(t):
            self._skip_blank()
            ch = self._peek()
            if ch == "":
                break
            if ch == "\n":
                self._line += 1
                self._i += 1
            elif ch == "#":
                self._skip_comment()
            elif ch == "[":
                is_aot = self._peek(1) == "["
                self._i += 2 if is_aot else 1
                parts = self._key()
                self._skip_blank()
                self._i += 2 if is_aot else 1
                table = self._resolve(parts, is_aot, aot_count)
                self.lines.setdefault(table, self._line)
            else:
                start = self._i
                parts = self._key()
                if self._i == start:            # not valid TOML: make progress regardless
                    self._i += 1
                    continue
                self._skip_blank()
                self._i += 1                      # '='
                path = table + tuple(parts)
                self.lines.setdefault(path, self._line)
                self._value(path)

    def _resolve(self, parts, is_aot, aot_count):
        """Header parts -> path, with the current index of every array of tables in it."""
        path = ()
        for n, part in enumerate(parts):
            path = path + (part,)
            if n == len(parts) - 1 and is_aot:
                count = aot_count.get(path, 0)
                aot_count[path] = count + 1
                path = path + (count,)
            elif path in aot_count:
                path = path + (aot_count[path] - 1,)
        return path

    def _key(self):
        """A dotted key (bare or quoted parts); leaves the position after the last part."""
        parts = []
        while True:
            self._skip_blank()
            ch = self._peek()
            if ch in "\"'":
                start = self._i
                self._string()
                parts.append(tomllib.loads("k = " + self.text[start:self._i])["k"])
            else:
                m = _BARE_KEY.match(self.text, self._i)
                if m is None:           # cannot happen in valid TOML; stop scanning the key
                    return parts
                parts.append(m.group())
                self._i = m.end()
            self._skip_blank()
            if self._peek() == ".":
                self._i += 1
                continue
            return parts

    def _string(self):
        t = self.text
        q = t[self._i]
        if t.startswith(q * 3, self._i):
            self._i += 3
            while self._i < len(t):
                ch = t[self._i]
                if ch == "\\" and q == '"':
                    if t[self._i + 1:self._i + 2] == "\n":
                        self._line += 1
                    self._i += 2
                    continue
                if ch == "\n":
                    self._line += 1
                if t.startswith(q * 3, self._i):
                    self._i += 3
                    while self._peek() == q:      # up to two quotes may end the content
                        self._i += 1
                    return
                self._i += 1
            return
        self._i += 1
        while self._i < len(t):
            ch = t[self._i]
            if ch == "\\" and q == '"':
                self._i += 2
                continue
            self._i += 1
            if ch == q:
                return

    def _value(self, path):
        self._skip_blank()
        ch = self._peek()
        if ch in "\"'":
            self._string()
        elif ch == "[":
            self._i += 1
            k = 0
            while True:
                self._skip_blank(newlines=True)
                if self._peek() in ("]", ""):
                    self._i += 1
                    return
                self.lines.setdefault(path + (k,), self._line)
                start = self._i
                self._value(path + (k,))
                self._skip_blank(newlines=True)
                if self._peek() == ",":
                    self._i += 1
                    k += 1
                elif self._i == start:          # not valid TOML: make progress regardless
                    self._i += 1
        elif ch == "{":
            self._i += 1
            while True:
                self._skip_blank(newlines=True)
                if self._peek() in ("}", ""):
                    self._i += 1
                    return
                if self._peek() == ",":
                    self._i += 1
                    continue
                start = self._i
                sub = path + tuple(self._key())
                if self._i == start:            # not valid TOML: make progress regardless
                    self._i += 1
                    continue
                self._skip_blank()
                self._i += 1                      # '='
                self.lines.setdefault(sub, self._line)
                self._value(sub)
        else:
            m = _SCALAR_END.search(self.text, self._i)
            self._i = len(self.text) if m is None else m.start()


class LocatedErrors:
    """Mixin for TOML readers holding ``self.text``, ``self.source`` and ``self._locator``:
    errors name the line of a key path, found only when an error needs it."""

    def line(self, path):
        if self._locator is None:
            self._locator = TomlLocator(self.text)
        return self._locator.locate(path)

    def fail(self, message, path, field=None):
        from ..errors import InputError
        if field is None:
            field = next((q for q in reversed(path) if isinstance(q, str)), None)
        raise InputError(message, self.source, self.line(path), field)
