"""An exclusive lock on a run or sweep directory, so that two processes never write one.

The lock is `fcntl.flock` on `<directory>/.lock`: the kernel releases it when its
holder exits, however it exits (kill -9 included), so a stale lock file never blocks
a later run. The file holds the holder's process id, for the message of a refused
second process. This module uses only the standard library.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_NAME = ".lock"


class DirectoryInUse(OSError):
    """Another process holds the lock; `holder` is its process id as it wrote it."""

    def __init__(self, directory: Path, holder: str):
        super().__init__(f"{directory} is in use by another process (pid {holder or 'unknown'})")
        self.directory, self.holder = directory, holder


class DirectoryLock:
    """Holds the lock of `directory` from `acquire()` (or `with`) until `release()`."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._file = None

    def acquire(self) -> DirectoryLock:
        """Take the lock, or raise `DirectoryInUse` at once (it never waits); an OSError
        where the lock file cannot be written."""
        handle = open(self.path, "a+")  # noqa: SIM115  (held until release)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip()
            handle.close()
            raise DirectoryInUse(self.directory, holder) from None
        except BaseException:
            handle.close()
            raise
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._file = handle
        return self

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
