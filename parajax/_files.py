"""Bounded reads of user-supplied input files (configs, sweep and design specs).

A path from the command line may name anything: ``/dev/zero``, a FIFO that
never sends, a directory or a multi-gigabyte file. `read_input_text` refuses
all of them from ``stat`` alone, before a byte is read, so a bad path costs
neither memory nor time. `parse_toml` turns the parser's own failures
(including the recursion limit of deeply nested arrays) into one-line errors.
"""

from __future__ import annotations

import os
import stat

import tomllib

__all__ = [
    "InputFileError",
    "MAX_INPUT_BYTES",
    "check_input_file",
    "one_line",
    "read_input_text",
    "parse_toml",
    "MAX_NESTING",
    "nesting_depth",
]

MAX_INPUT_BYTES = 4 * 1024 * 1024  # far above any real config; a table file has its own loader
#: the deepest nesting of tables and arrays an input file may have. The
#: deepest real input (a design spec) nests 3 levels; the limit keeps every
#: later step (copies, comparisons, reprs) far from Python's recursion limit.
MAX_NESTING = 64


def one_line(text: str) -> str:
    """`text` with line breaks and other control characters escaped (``\\n``).

    A path or a quoted TOML key may hold a newline; an error message that
    quotes it must still be one line.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class InputFileError(ValueError):
    """An input file that cannot be read. ``str(err)`` is one line; ``line`` is 0 if none."""

    def __init__(self, path: str, message: str, line: int = 0):
        self.path = one_line(path)
        self.line = line
        self.message = one_line(message)
        super().__init__(f"{self.path}: {self.message}")


def check_input_file(
    path: str | os.PathLike, *, what: str, max_bytes: int = MAX_INPUT_BYTES
) -> os.stat_result:
    """Refuse, from ``stat`` alone, a path that is not a regular file of at most `max_bytes`.

    For files that another loader reads (an aero table named inside a
    config): the loader then never opens a device, a FIFO or a huge file.
    Raises `InputFileError` as `read_input_text` does; returns the stat.
    """
    path = os.fspath(path)
    if path == "":
        raise InputFileError("''", f"{what}: empty path")
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputFileError(path, f"cannot read {what}: {exc.strerror}") from None
    except ValueError:  # an embedded NUL byte
        raise InputFileError(repr(path), f"{what}: invalid path") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(path, f"{what} is not a regular file")
    if st.st_size > max_bytes:
        raise InputFileError(path, f"{what} is {st.st_size} bytes; the limit is {max_bytes} bytes")
    return st


def read_input_text(path: str | os.PathLike, *, what: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of a regular file of at most `max_bytes`, checked before reading.

    Arguments:
        path: the file.
        what: what the file is, for the message ("config file", "sweep spec").
        max_bytes: the size cap.

    Raises `InputFileError` naming the path and the reason: missing,
    not a regular file (a device, FIFO, socket or directory), over the cap,
    unreadable or not UTF-8.
    """
    path = os.fspath(path)
    check_input_file(path, what=what, max_bytes=max_bytes)
    try:
        # O_NONBLOCK: should the path have been swapped for a FIFO since the
        # stat, opening it must not wait for a writer.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise InputFileError(path, f"cannot read {what}: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise InputFileError(path, f"{what} is not a regular file")
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise InputFileError(path, f"{what} is over the limit of {max_bytes} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputFileError(path, f"{what} is not UTF-8 text", line) from None


def nesting_depth(value, limit: int = MAX_NESTING) -> int:
    """The depth of nested dicts and lists in `value` (a scalar is 0), counted
    without recursion; stops counting once past `limit` (returns limit + 1)."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, (list, tuple)):
            children = v
        else:
            continue
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        stack.extend((c, d + 1) for c in children)
    return deepest


def parse_toml(text: str, *, path: str, what: str) -> dict:
    """`tomllib.loads`, with the parser's other failures reported as input errors.

    `tomllib.TOMLDecodeError` is re-raised unchanged, so a caller can read
    its line and column. A `RecursionError` (arrays or inline tables nested
    too deeply for the parser), tables and arrays nested more than
    `MAX_NESTING` levels (``[a.a.a...]`` headers), and the `ValueError` of an
    integer literal longer than Python's integer-string limit become
    `InputFileError`.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        raise
    except RecursionError:
        raise InputFileError(path, f"{what}: values nested too deeply") from None
    except ValueError as exc:  # int("9" * 5000): over sys.get_int_max_str_digits()
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        # Python's own advice (raise the interpreter's limit) is not the user's remedy
        first = first.split("; use sys.set_int_max_str_digits")[0]
        raise InputFileError(path, f"{what}: a value cannot be read: {first}") from None
    # [a.a.a...] headers nest tables without limit and without recursion in
    # the parser; whatever reads the data next may recurse, so refuse it here
    if nesting_depth(data) > MAX_NESTING:
        raise InputFileError(
            path,
            f"{what}: values nested too deeply (tables and arrays at most {MAX_NESTING} levels)",
        )
    return data
