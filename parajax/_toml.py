"""Helpers shared by the TOML loaders (config, sweep spec, design spec).

`KeyLines` finds the line of a table or key in the text, `Interval` is the
allowed range of a numeric key, `finite_number` the common number check,
`show_value` the one display of a user value in a message, `TomlKeyError`
the one-line ``FILE:LINE: key 'x': message`` error and `syntax_error` that
error for a file TOML refuses. The bounded reads and the parse itself are in
`parajax._files`.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import tomllib

from ._files import InputFileError, one_line, parse_toml, read_input_text

__all__ = [
    "KeyLines",
    "Interval",
    "TomlKeyError",
    "key_message",
    "syntax_error",
    "read_toml",
    "placed_in",
    "show_value",
    "suggest",
    "finite_number",
    "NotANumber",
]


def show_value(v, limit: int = 40) -> str:
    """A user value as a message shows it: its repr (booleans spelt as in TOML),
    cut to `limit` characters; an integer too long to print usefully is
    described by its number of digits."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int) and abs(v) >= 10**20:
        # str() of an integer of over 4300 digits raises; say so without it
        digits = len(str(abs(v))) if abs(v) < 10**4000 else "over 4000"
        return f"an integer of {digits} digits"
    try:
        s = repr(v)
    except (RecursionError, ValueError):  # a deeply nested value, a huge int inside it
        s = f"a {type(v).__name__}"
    return s if len(s) <= limit else s[: limit - 3] + "..."


def suggest(word: str, choices: Sequence[str]) -> str:
    """``; did you mean 'x'?`` with the nearest of `choices`, else ``; allowed: ...``."""
    # the same name in other case first ('C_na' is 'C_Na', not the closer 'C_Ta')
    near = [c for c in choices if c.lower() == word.lower()]
    if not near:
        near = difflib.get_close_matches(word, choices, n=1, cutoff=0.5)
    if near:
        return f"; did you mean '{near[0]}'?"
    return f"; allowed: {', '.join(choices)}"


def key_message(path: str | None, line: int, key: str | None, message: str) -> str:
    """``FILE:LINE: key 'x': message`` on one line; ``FILE: ...`` when `line` is 0
    (an error of the whole file), no ``FILE...: `` when `path` is None (a value
    that came from no file), and no ``key 'x': `` when `key` is None."""
    where = "" if path is None else f"{path}:{line}: " if line > 0 else f"{path}: "
    # a quoted key or a path may hold a newline: keep the message one line
    return one_line(where + (f"key '{key}': " if key else "") + message)


class TomlKeyError(ValueError):
    """A bad key of a TOML input file; ``str(err)`` is `key_message`'s line.

    Validation that works on the parsed data raises it with ``path=None``
    (``key 'x': message``); the file loader then places it with `at`.
    `line_key` is the key whose line the error points at when that is not
    `key` itself (a missing key points at its table).
    """

    def __init__(
        self,
        path: str | None,
        line: int,
        key: str | None,
        message: str,
        line_key: str | None = None,
    ):
        self.path = path
        self.line = line
        self.key = key
        self.message = message
        self.line_key = line_key
        super().__init__(key_message(path, line, key, message))

    def at(self, path: str, keys: KeyLines) -> TomlKeyError:
        """This error placed in the file `path`, at the line `keys` gives its key
        (or `line_key`): the line of the key, else of its nearest table."""
        target = self.line_key if self.line_key is not None else self.key
        line = keys.line_of(tuple(target.split("."))) if target else 1
        return type(self)(path, line, self.key, self.message, self.line_key)


def syntax_error(text: str, exc: Exception) -> tuple[int, str | None, str]:
    """(line, key, message) of a file that TOML refuses: the line TOML names, the
    key being defined on it (if any) and TOML's own message, without Python's
    position wording."""
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
    if m:
        line = int(m.group(1))
        msg = msg[: m.start()].strip() + f" (column {m.group(2)})"
    else:  # "(at end of document)"
        line = text.count("\n") + 1
    key = None
    lines = text.splitlines()
    if 1 <= line <= len(lines):
        parts, rest = KeyLines.parse_key(lines[line - 1], 0)
        if parts and rest < len(lines[line - 1]) and lines[line - 1][rest] == "=":
            # The lines before the error parsed, so the scanner can say
            # which table the offending key belongs to.
            table = KeyLines("\n".join(lines[: line - 1])).table
            key = ".".join(table + tuple(parts))
    msg = msg[:1].lower() + msg[1:]
    return line, key, f"TOML syntax error: {msg}"


class NotANumber(ValueError):
    """Raised by `finite_number`; ``reason`` is "type", "overflow" or "nonfinite"."""

    def __init__(self, reason: str, value):
        self.reason = reason
        self.value = value
        super().__init__(f"{reason}: {value!r}"[:200])


def finite_number(value) -> float:
    """`value` as a finite float. A boolean or a non-number is "type", an integer
    beyond the float range "overflow", an inf or nan "nonfinite" (`NotANumber`)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NotANumber("type", value)
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range (~1.8e308)
        raise NotANumber("overflow", value) from None
    if not math.isfinite(x):
        raise NotANumber("nonfinite", value)
    return x


def read_toml(path: str, *, what: str, error: type[TomlKeyError]) -> tuple[str, dict]:
    """The text and the parsed data of the TOML file `path` (a `what`, for messages).

    The file is checked before it is read (`parajax._files.read_input_text`).
    A file that cannot be read raises `error` of the whole file (``FILE:
    message``); a file TOML refuses raises `error` at TOML's line
    (`syntax_error`).
    """
    try:
        text = read_input_text(path, what=what)
    except InputFileError as exc:
        raise error(exc.path, exc.line, None, exc.message) from None
    try:
        return text, parse_toml(text, path=path, what=what)
    except InputFileError as exc:  # nested too deeply, an integer of too many digits
        raise error(exc.path, exc.line, None, exc.message) from None
    except tomllib.TOMLDecodeError as exc:
        raise error(path, *syntax_error(text, exc)) from None


@contextlib.contextmanager
def placed_in(path: str, text: str):
    """Place a `TomlKeyError` that the block raises without a file (``path=None``)
    in the file `path` whose text is `text`: at the line of its key (`TomlKeyError.at`)."""
    try:
        yield
    except TomlKeyError as exc:
        if exc.path is not None:
            raise
        raise exc.at(path, KeyLines(text)) from None


# ---------------------------------------------------------------------------
# Locating keys in the TOML text
# ---------------------------------------------------------------------------

_BARE = re.compile(r"[A-Za-z0-9_\-]+")


class KeyLines:
    """Line numbers (1-based) of tables and keys in a TOML document.

    A deliberately small scanner: it follows [table] and [[array]] headers,
    dotted and quoted keys, and skips over strings (including multi-line
    ones), comments and values that span several lines (arrays, inline
    tables), so a ``key =`` inside a string or an array is never mistaken
    for a key. Keys inside inline tables resolve to the line of the inline
    table's own key. It runs only on text that tomllib has already accepted.
    """

    def __init__(self, text: str):
        self.lines: dict[tuple[str, ...], int] = {}
        self.table: tuple[str, ...] = ()  # the table open at the end of the text
        self._scan(text)

    def line_of(self, path: tuple[str, ...]) -> int:
        """Line of `path`, else of its nearest defined parent, else 1."""
        for n in range(len(path), 0, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return 1

    # -- the scanner -----------------------------------------------------
    def _scan(self, text: str) -> None:
        table: tuple[str, ...] = ()
        implicit: set[tuple[str, ...]] = set()  # tables defined only by [a.b] headers
        depth = 0  # bracket/brace depth of a value still open from earlier lines
        ml_delim: str | None = None  # open multi-line string delimiter
        for lineno, line in enumerate(text.splitlines(), start=1):
            pos = 0
            if ml_delim is not None:
                end = line.find(ml_delim)
                if end < 0:
                    continue
                pos = end + 3
                ml_delim = None
                depth, ml_delim = self._skip_value(line, pos, depth)
                continue
            if depth > 0:
                depth, ml_delim = self._skip_value(line, 0, depth)
                continue
            stripped = line.lstrip()
            if not stripped or stripped.startswith("#"):
                continue
            if stripped.startswith("["):
                array = stripped.startswith("[[")
                body = stripped[2:] if array else stripped[1:]
                parts, rest = self.parse_key(body, 0)
                if parts is not None:
                    table = tuple(parts)
                    if table in implicit:  # [a] after [a.b]: the header itself
                        implicit.discard(table)
                        self.lines[table] = lineno
                    self.lines.setdefault(table, lineno)
                    # [a.b] defines table a implicitly: a's line is its first
                    # mention, until a header [a] of its own
                    for n in range(1, len(table)):
                        if table[:n] not in self.lines:
                            self.lines[table[:n]] = lineno
                            implicit.add(table[:n])
                continue
            parts, rest = self.parse_key(line, 0)
            if parts is None or rest >= len(line) or line[rest] != "=":
                continue
            path = table + tuple(parts)
            for n in range(len(table) + 1, len(path) + 1):
                self.lines.setdefault(path[:n], lineno)
            depth, ml_delim = self._skip_value(line, rest + 1, 0)
        self.table = table

    @staticmethod
    def parse_key(s: str, pos: int) -> tuple[list[str] | None, int]:
        """Parse a (dotted, possibly quoted) key starting at s[pos]; return its
        parts and the index of the first non-blank character after it."""
        parts: list[str] = []
        n = len(s)
        while True:
            while pos < n and s[pos] in " \t":
                pos += 1
            if pos >= n:
                return None, pos
            c = s[pos]
            if c in "\"'":
                end = s.find(c, pos + 1)
                while c == '"' and end > 0 and s[end - 1] == "\\":
                    end = s.find(c, end + 1)
                if end < 0:
                    return None, pos
                raw = s[pos + 1 : end]
                if c == '"' and "\\" in raw:  # let tomllib undo the escapes
                    try:
                        raw = next(iter(tomllib.loads(s[pos : end + 1] + " = 0")))
                    except tomllib.TOMLDecodeError:
                        pass
                parts.append(raw)
                pos = end + 1
            else:
                m = _BARE.match(s, pos)
                if not m:
                    return None, pos
                parts.append(m.group())
                pos = m.end()
            while pos < n and s[pos] in " \t":
                pos += 1
            if pos < n and s[pos] == ".":
                pos += 1
                continue
            return parts, pos

    @staticmethod
    def _skip_value(s: str, pos: int, depth: int) -> tuple[int, str | None]:
        """Skip a value from s[pos] to the end of the line; return the bracket
        depth still open and an open multi-line string delimiter, if any."""
        n = len(s)
        while pos < n:
            c = s[pos]
            if c == "#":
                break
            if c in "\"'":
                if s.startswith(c * 3, pos):
                    end = s.find(c * 3, pos + 3)
                    if end < 0:
                        return depth, c * 3
                    pos = end + 3
                    continue
                end = pos + 1
                while end < n and s[end] != c:
                    end += 2 if (c == '"' and s[end] == "\\") else 1
                pos = end + 1
                continue
            if c in "[{":
                depth += 1
            elif c in "]}":
                depth -= 1
            pos += 1
        return max(depth, 0), None


# ---------------------------------------------------------------------------
# Schema
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Interval:
    """A numeric key's allowed interval, with its unit and meaning (for messages)."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    what: str = ""

    def interval(self) -> str:
        def f(x):
            return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"

        lb = "(" if self.lo_open or self.lo == -math.inf else "["
        rb = ")" if self.hi_open or self.hi == math.inf else "]"
        return f"{lb}{f(self.lo)}, {f(self.hi)}{rb}"

    def ok(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if (v <= self.lo) if self.lo_open else (v < self.lo):
            return False
        if (v >= self.hi) if self.hi_open else (v > self.hi):
            return False
        return True
