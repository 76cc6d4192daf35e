"""A Python that runs another commit of parce_bench, for the bench scripts' side-by-side runs.

    with baseline_checkout("27701ba") as python:
        subprocess.run([python, "-m", "parce_bench", ...])

The commit is checked out as a git worktree and installed editable into a virtual
environment that borrows this environment's packages (torch, pybullet, Hydra...), so nothing
is downloaded or built again and both sides run on the same libraries.
"""

from __future__ import annotations

import contextlib
import site
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def head_commit() -> str:
    """This checkout's short commit hash."""
    return subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()


def baseline_python(commit: str, folder: Path) -> Path:
    """A Python that imports parce_bench from ``commit``: a worktree of it in
    ``folder/tree``, installed editable into ``folder/venv``."""
    tree, venv = folder / "tree", folder / "venv"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit],
        check=True,
        capture_output=True,
    )
    # no pip of its own: its bundled setuptools would shadow the borrowed one
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    packages = subprocess.run(
        [str(python), "-c", "import site; print(site.getsitepackages()[0])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    Path(packages, "borrowed.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps"]
        + ["--no-build-isolation", "-e", str(tree)],
        check=True,
    )
    return python


@contextlib.contextmanager
def baseline_checkout(commit: str, folder: Path | None = None) -> Iterator[Path]:
    """:func:`baseline_python` for ``commit``, its worktree removed on exit."""
    folder = folder or Path(tempfile.mkdtemp(prefix="parce_bench_baseline_"))
    try:
        yield baseline_python(commit, folder)
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder / "tree")],
            check=False,
            capture_output=True,
        )
