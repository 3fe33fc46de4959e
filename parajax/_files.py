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

__all__ = ["InputFileError", "MAX_INPUT_BYTES", "read_input_text", "parse_toml"]

MAX_INPUT_BYTES = 4 * 1024 * 1024  # far above any real config; a table file has its own loader


class InputFileError(ValueError):
    """An input file that cannot be read. ``str(err)`` is one line; ``line`` is 0 if none."""

    def __init__(self, path: str, message: str, line: int = 0):
        self.path = path
        self.line = line
        self.message = message
        super().__init__(f"{path}: {message}")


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
    if path == "":
        raise InputFileError("''", f"{what}: empty path")
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputFileError(path, f"cannot read {what}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(path, f"{what} is not a regular file")
    if st.st_size > max_bytes:
        raise InputFileError(path, f"{what} is {st.st_size} bytes; the limit is {max_bytes} bytes")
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


def parse_toml(text: str, *, path: str, what: str) -> dict:
    """`tomllib.loads`, with nesting too deep for the parser reported as an input error.

    `tomllib.TOMLDecodeError` is re-raised unchanged, so a caller can read
    its line and column; a `RecursionError` becomes `InputFileError`.
    """
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise InputFileError(path, f"{what}: values nested too deeply") from None
