"""Who may write a sweep store: the one-writer lock beside it, and the
leftovers of writers that died while creating one."""

from __future__ import annotations

import os
import shutil

__all__ = ["StoreLock", "remove_stale_creations"]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):  # another user's, or no such number
        return True
    return True


def remove_stale_creations(path: str) -> list[str]:
    """Remove ``PATH.creating-PID`` directories whose process is gone (a kill
    during `create_store`); the ones of a living process are left alone.
    Returns the removed paths."""
    parent = os.path.dirname(os.path.abspath(path)) or "."
    prefix = os.path.basename(os.path.abspath(path)) + ".creating-"
    removed = []
    try:
        names = os.listdir(parent)
    except OSError:
        return removed
    for name in names:
        pid = name[len(prefix) :]
        if not name.startswith(prefix) or not pid.isdigit():
            continue
        if int(pid) == os.getpid() or _pid_alive(int(pid)):
            continue
        stale = os.path.join(parent, name)
        shutil.rmtree(stale, ignore_errors=True)
        removed.append(stale)
    return removed


class StoreLock:
    """One writer per store: an exclusive lock on ``STORE.lock``, taken without
    waiting. The lock file sits beside the store (Zarr would warn about a
    foreign file inside it); the lock is released when the writer ends or dies.

    The file is removed when the writer ends, while it still holds the lock.
    That is safe with flock semantics because a taker checks, once it holds
    the lock, that the file it locked is still the one at the path: a process
    that opened the file just before it was removed finds it gone and tries
    again with a fresh file, so two writers never hold "the" lock at once. (A
    writer killed outright leaves the file, empty and unlocked; the next run
    takes it.) Where `fcntl` is missing, `filelock` takes the lock and the
    file stays."""

    def __init__(self, path: str):
        self.path = f"{os.path.abspath(path)}.lock"
        self._fd: int | None = None
        self._lock = None

    def _busy(self):
        return ValueError(
            f"store {self.path[:-5]!r} is being written by another parajax process "
            f"(lock {self.path}); wait for it to end"
        )

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return self._enter_filelock()
        for _ in range(100):  # each retry means the file was removed under us
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise ValueError(
                    f"cannot take the store lock {self.path}: {exc.strerror}"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise self._busy() from None
            except OSError as exc:
                os.close(fd)
                raise ValueError(
                    f"cannot take the store lock {self.path}: {exc.strerror}"
                ) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                return self
            os.close(fd)  # locked a file another writer removed on ending
        raise self._busy()

    def _enter_filelock(self):  # pragma: no cover - not POSIX
        import filelock

        self._lock = filelock.FileLock(self.path, timeout=0)
        try:
            self._lock.acquire()
        except filelock.Timeout:
            raise self._busy() from None
        except OSError as exc:
            raise ValueError(f"cannot take the store lock {self.path}: {exc.strerror}") from None
        return self

    def __exit__(self, *exc):
        if self._lock is not None:  # pragma: no cover - not POSIX
            self._lock.release()
            return
        fd, self._fd = self._fd, None
        try:
            os.unlink(self.path)  # still held: see the class docstring
        except OSError:
            pass
        finally:
            os.close(fd)
