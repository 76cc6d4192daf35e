"""Exclusive ``flock`` locks that a forked child process does not keep.

A forked process holds copies of its parent's file descriptors, and a ``flock`` lasts while
any copy is open: a render worker (:class:`parce_bench.sim.dataset.RenderPool`) would keep
the run folder's and the cache's locks after its parent died, so that the rerun is refused
or waits. Every lock taken here is closed in the child right after a fork.
"""

from __future__ import annotations

import fcntl
import os

_held: set[int] = set()


def lock(fd: int, blocking: bool = True) -> None:
    """Take the exclusive lock on ``fd``; ``blocking=False`` raises BlockingIOError when
    another process holds it."""
    fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    _held.add(fd)


def forget(fd: int) -> None:
    """Stop tracking ``fd`` (call before closing it, which releases the lock)."""
    _held.discard(fd)


def _close_in_child() -> None:
    for fd in _held:
        os.close(fd)
    _held.clear()


os.register_at_fork(after_in_child=_close_in_child)
