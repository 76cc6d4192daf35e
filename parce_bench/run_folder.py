"""``results.json``: the machine-readable contract of a run folder (keys: README, Design).

Tasks add their sections (``overall``, ``regional``, ``navigation``, ...) with
:func:`update_results`; the composed config is always stored under ``config``. Writes are
atomic, so a killed run never leaves half a file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import TracebackType
from typing import Any

from parce_bench import file_locks
from parce_bench.cache import atomic_write_json
from parce_bench.errors import CorruptArtifactError, RunFolderBusyError

RESULTS_FILE = "results.json"
#: The lock file a task holds in its run folder (:class:`RunFolderLock`).
LOCK_FILE = ".lock"
#: What to do about a corrupt results.json (never removed for the user: it may hold results).
FIX_HINT = "delete it, or run into a fresh folder (hydra.run.dir=<new folder>)."


def read_results(folder: str | Path, hint: str = FIX_HINT) -> dict[str, Any]:
    """The results of a run folder ({} when it has none yet).

    A cut or hand-edited file raises :class:`CorruptArtifactError` naming it and ending with
    ``hint`` (what to do about it) instead of being overwritten.
    """
    path = Path(folder) / RESULTS_FILE
    if not path.is_file():
        return {}
    try:
        results = json.loads(path.read_text())
    except ValueError as error:  # JSONDecodeError, or bytes that are not UTF-8
        raise CorruptArtifactError(f"{path} is not valid JSON ({error}); {hint}") from error
    if not isinstance(results, dict):
        kind = type(results).__name__
        raise CorruptArtifactError(f"{path} holds a JSON {kind}, not an object; {hint}")
    return results


def update_results(
    folder: str | Path, sections: dict[str, Any], config: dict[str, Any] | None = None
) -> Path:
    """Merge ``sections`` into ``<folder>/results.json`` (one level deep) and store the run's
    composed ``config`` (:attr:`parce_bench.run.RunConfig.composed`)."""
    results = read_results(folder)
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(results.get(key), dict):
            results[key].update(value)
        else:
            results[key] = value
    if config is not None:
        results["config"] = config
    return atomic_write_json(Path(folder) / RESULTS_FILE, results)


class RunFolderLock:
    """An exclusive ``flock`` on ``<folder>/.lock`` for as long as a task runs in the folder,
    so that a second process on the same folder is refused (:class:`RunFolderBusyError`,
    naming the folder and the holder's pid) instead of both writing ``trials.jsonl`` and
    ``results.json``. The kernel drops the lock when the holder dies, even by SIGKILL; the
    file stays (harmless, and removing it would race with the next holder). The holder
    removes the temporary files a killed run's atomic writes left (``.<name>.*.tmp``)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None

    def __enter__(self) -> RunFolderLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            file_locks.lock(fd, blocking=False)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunFolderBusyError(
                f"{self.folder} is in use by another parce_bench process (pid {holder}); wait "
                "for it to end, or choose another folder (hydra.run.dir=<new folder>)."
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        # with the lock held, a temporary file of an atomic write here is a killed run's
        for stale in self.folder.glob(".*.tmp"):
            if stale.is_file():
                stale.unlink(missing_ok=True)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._fd is not None:
            file_locks.forget(self._fd)
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = None
