"""Content-addressed artifact cache (datasets, trained models, fitted estimators).

An artifact lives in ``<root>/<kind>/<key>/`` where ``key`` is a hash of exactly the config
that determines it. It is built in a temporary folder and renamed into place, so a killed
build never leaves a half-written artifact under a valid key. ``manifest.json`` records the
config, package versions and a SHA-256 of every file; a truncated or altered file is detected
on use, reported with a warning, and rebuilt. Nothing is unpickled: arrays are ``.npz`` loaded
with ``allow_pickle=False`` and weights are state dicts loaded with ``weights_only=True``.

The root is ``$PARCE_BENCH_CACHE`` or ``~/.cache/parce_bench``.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
import platform
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, packages_distributions, version
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from parce_bench import file_locks
from parce_bench.errors import ConfigError, CorruptArtifactError

MANIFEST = "manifest.json"


def cache_root() -> Path:
    """The cache root: ``$PARCE_BENCH_CACHE`` or ``~/.cache/parce_bench``."""
    env = os.environ.get("PARCE_BENCH_CACHE")
    if not env:
        return Path.home() / ".cache" / "parce_bench"
    root = Path(env).expanduser()
    # refused now with the variable's name, not later by mkdir as a bare NotADirectoryError
    existing = next(p for p in (root, *root.parents) if p.exists())
    if not existing.is_dir():
        raise ConfigError(
            f"PARCE_BENCH_CACHE={env} cannot be the cache folder: {existing} is a file. "
            "Point PARCE_BENCH_CACHE at a folder (created if missing) or unset it."
        )
    return root


def config_hash(config: Mapping[str, Any]) -> str:
    """Stable 16-hex-digit hash of a JSON-serialisable config."""
    canonical = json.dumps(config, sort_keys=True, default=_json_default)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple | set):
        return list(value)
    raise TypeError(f"Config value {value!r} of type {type(value).__name__} is not hashable.")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB chunks (the manifest's checksum)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of the packages an artifact depends on, recorded in its manifest."""
    out = {"python": platform.python_version()}
    for name in ("parce_bench", "torch", "numpy", "pybullet", "scikit-learn", "pytorch-ood"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def code_identity(*modules: ModuleType | str) -> str:
    """A 16-hex-digit identity of the code of ``modules`` (module objects or dotted names),
    for the cache key of an artifact that code builds, so that editing a plugin, the
    simulator or the training and rerunning builds the artifact again instead of reusing one
    the old code made.

    A module of this distribution (``parce_bench.*``) counts by a SHA-256 of its source
    file; a module installed from another distribution by that distribution's name and
    version (its files do not change under a given version); any other module by its source
    file too. A module without a source file counts by its name alone.
    """
    parts = []
    for module in modules:
        if isinstance(module, str):
            module = importlib.import_module(module)
        name = module.__name__
        top = name.partition(".")[0]
        distributions = [] if top == "parce_bench" else _distributions().get(top, [])
        source = getattr(module, "__file__", None)
        if distributions:
            parts.append(f"{name}: " + ", ".join(f"{d}=={version(d)}" for d in distributions))
        elif source and Path(source).is_file():
            parts.append(f"{name}: {file_sha256(Path(source))}")
        else:
            parts.append(f"{name}: (no source)")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


@functools.cache
def _distributions() -> Mapping[str, list[str]]:
    return packages_distributions()  # scans every installed distribution: once a process


# --- atomic single-file writes ------------------------------------------------------------
def _umask() -> int:
    """The process's umask (read by setting it, so set it straight back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would hide results from a team
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` so that readers see the old or the new file, never half."""
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(text)
    return Path(path)


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """:func:`atomic_write_text` of ``data`` as indented JSON (numpy values converted)."""
    return atomic_write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def save_arrays(path: str | Path, **arrays: np.ndarray) -> Path:
    """Save named numpy arrays (no object arrays, so loading never unpickles)."""
    for name, array in arrays.items():
        if np.asarray(array).dtype == object:
            raise TypeError(f"Array '{name}' has dtype object, which would need pickle.")
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
    return Path(path)


def load_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Arrays saved by :func:`save_arrays`; a cut or altered file raises
    :class:`CorruptArtifactError` naming it."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except Exception as error:
        raise CorruptArtifactError(f"Cannot read arrays from {path}: {error}") from error


# --- the cache ----------------------------------------------------------------------------
def as_cache(cache: ArtifactCache | str | Path | None) -> ArtifactCache:
    """``cache`` itself, a cache at that folder, or (None) the default cache."""
    if cache is None:
        return ArtifactCache()
    if isinstance(cache, str | Path):
        return ArtifactCache(cache)
    if not isinstance(cache, ArtifactCache):
        raise TypeError(f"Expected an ArtifactCache or a folder, got {type(cache).__name__}.")
    return cache


class ArtifactCache:
    """Build-once, verify-on-use storage for artifacts keyed by their config.

    >>> cache = ArtifactCache()                                  # doctest: +SKIP
    >>> folder = cache.get_or_build("dataset", cfg, build_fn)   # doctest: +SKIP

    ``build_fn(folder)`` writes the artifact's files into ``folder`` (a temporary directory);
    the cache then writes the manifest and moves the folder into place.
    """

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(root) if root is not None else cache_root()

    def path(self, kind: str, config: Mapping[str, Any]) -> Path:
        return self.root / kind / config_hash(config)

    def verify(self, folder: Path) -> None:
        """Raise :class:`CorruptArtifactError` unless ``folder`` matches its manifest."""
        manifest_path = folder / MANIFEST
        if not manifest_path.is_file():
            raise CorruptArtifactError(f"{folder} has no manifest (a partial artifact).")
        try:
            manifest = json.loads(manifest_path.read_text())
            # valid JSON of another shape (a list, "files" not a mapping) is corrupt too
            files = {
                name: (entry["size"], entry["sha256"]) for name, entry in manifest["files"].items()
            }
        except (ValueError, KeyError, TypeError, AttributeError) as error:
            raise CorruptArtifactError(
                f"{manifest_path} is unreadable or malformed: {type(error).__name__}: {error}"
            ) from error
        for name, (size, sha256) in files.items():
            file = folder / name
            if not file.is_file():
                raise CorruptArtifactError(f"{file} is missing.")
            if file.stat().st_size != size or file_sha256(file) != sha256:
                raise CorruptArtifactError(f"{file} does not match its checksum (altered or cut).")

    def manifest(self, folder: Path) -> dict[str, Any]:
        return json.loads((folder / MANIFEST).read_text())

    def get(self, kind: str, config: Mapping[str, Any]) -> Path | None:
        """The verified artifact folder, or None when absent (corrupt ones are removed)."""
        folder = self.path(kind, config)
        if not folder.exists():
            return None
        try:
            self.verify(folder)
        except CorruptArtifactError as error:
            warnings.warn(f"Rebuilding corrupt {kind} artifact: {error}", stacklevel=2)
            shutil.rmtree(folder, ignore_errors=True)
            return None
        return folder

    def get_or_build(
        self,
        kind: str,
        config: Mapping[str, Any],
        build: Callable[[Path], None],
    ) -> Path:
        """Return the artifact for ``config``, building it first if needed.

        Concurrent callers (sweep jobs) wait on a lock so each artifact is built once.
        """
        folder = self.path(kind, config)
        found = self.get(kind, config)
        if found is not None:
            return found
        try:
            folder.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:  # a read-only or virtual file system, no permission
            raise ConfigError(
                f"Cannot create the cache folder {folder.parent} ({error.strerror}); point "
                "PARCE_BENCH_CACHE at a folder you can write to."
            ) from error
        with open(folder.parent / f".{folder.name}.lock", "w") as lock, _locked(lock.fileno()):
            found = self.get(kind, config)  # another process may have built it meanwhile
            if found is not None:
                return found
            # with the lock held, a build folder left here is a killed build's (SIGKILL, OOM)
            for stale in folder.parent.glob(f".{folder.name}.*"):
                if stale.is_dir():
                    shutil.rmtree(stale, ignore_errors=True)
            tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}."))
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's 0700 would keep a shared cache private
            try:
                start = time.perf_counter()
                build(tmp)
                files = {
                    str(p.relative_to(tmp)): {"size": p.stat().st_size, "sha256": file_sha256(p)}
                    for p in sorted(tmp.rglob("*"))
                    if p.is_file()
                }
                manifest = {
                    "kind": kind,
                    "key": folder.name,
                    "config": dict(config),
                    "versions": package_versions(),
                    "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
                    "build_seconds": round(time.perf_counter() - start, 3),
                    "files": files,
                }
                atomic_write_json(tmp / MANIFEST, manifest)
                if folder.exists():  # a stale corrupt folder that get() could not remove
                    shutil.rmtree(folder)
                os.replace(tmp, folder)
            finally:
                if tmp.exists():
                    shutil.rmtree(tmp, ignore_errors=True)
        return folder


@contextmanager
def _locked(fd: int) -> Iterator[None]:
    """The exclusive lock on ``fd`` while the block runs (released when ``fd`` closes)."""
    file_locks.lock(fd)
    try:
        yield
    finally:
        file_locks.forget(fd)
