import json
import os

import numpy as np
import pytest
import torch
from helpers import run_main

from parce_bench.cache import (
    ArtifactCache,
    atomic_write_json,
    config_hash,
    load_arrays,
    save_arrays,
)
from parce_bench.errors import ConfigError, CorruptArtifactError
from parce_bench.weights import load_state_dict

pytestmark = pytest.mark.unit


def _builder(calls):
    def build(folder):
        calls.append(folder)
        save_arrays(folder / "data.npz", x=np.arange(10))
        torch.save({"w": torch.ones(3)}, folder / "weights.pt")

    return build


def test_builds_once_and_reuses(tmp_path):
    cache, calls = ArtifactCache(tmp_path), []
    first = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    second = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    assert first == second and len(calls) == 1
    manifest = json.loads((first / "manifest.json").read_text())
    assert manifest["config"] == {"a": 1}
    assert set(manifest["files"]) == {"data.npz", "weights.pt"}
    assert "torch" in manifest["versions"]
    np.testing.assert_array_equal(load_arrays(first / "data.npz")["x"], np.arange(10))
    assert torch.equal(load_state_dict(first / "weights.pt")["w"], torch.ones(3))


def test_key_depends_on_config_only():
    assert config_hash({"a": 1, "b": [1, 2]}) == config_hash({"b": [1, 2], "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})


def test_truncated_file_is_detected_and_rebuilt(tmp_path):
    cache, calls = ArtifactCache(tmp_path), []
    folder = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    data = (folder / "data.npz").read_bytes()
    (folder / "data.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptArtifactError, match="checksum"):
        cache.verify(folder)
    with pytest.warns(UserWarning, match="Rebuilding corrupt"):
        rebuilt = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    assert len(calls) == 2
    cache.verify(rebuilt)


def test_partial_artifact_without_manifest_is_rebuilt(tmp_path):
    cache, calls = ArtifactCache(tmp_path), []
    partial = cache.path("thing", {"a": 1})
    partial.mkdir(parents=True)
    (partial / "data.npz").write_bytes(b"half")
    with pytest.warns(UserWarning, match="no manifest"):
        cache.get_or_build("thing", {"a": 1}, _builder(calls))
    assert len(calls) == 1


def test_failed_build_leaves_nothing(tmp_path):
    cache = ArtifactCache(tmp_path)

    def broken(folder):
        (folder / "x.txt").write_text("half")
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        cache.get_or_build("thing", {"a": 1}, broken)
    assert cache.get("thing", {"a": 1}) is None
    assert [p.name for p in (tmp_path / "thing").iterdir() if not p.name.endswith(".lock")] == []


def test_cache_root_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("PARCE_BENCH_CACHE", str(tmp_path / "c"))
    assert ArtifactCache().root == tmp_path / "c"


def test_no_pickle_in_arrays(tmp_path):
    with pytest.raises(TypeError, match="pickle"):
        save_arrays(tmp_path / "x.npz", bad=np.array([{"a": 1}], dtype=object))


class Evil:
    """Any class: unpickling it would run arbitrary code paths."""


def test_pickled_weights_are_refused(tmp_path):
    torch.save({"obj": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(CorruptArtifactError):
        load_state_dict(tmp_path / "evil.pt")


@pytest.mark.parametrize(
    "manifest",
    [[1, 2], {"files": ["data.npz"]}, {"files": {"data.npz": "abc"}}, {"files": {"x": {}}}],
)
def test_manifest_of_the_wrong_shape_is_corrupt_and_rebuilt(tmp_path, manifest):
    cache, calls = ArtifactCache(tmp_path), []
    folder = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CorruptArtifactError, match="manifest.json is unreadable or malformed"):
        cache.verify(folder)
    with pytest.warns(UserWarning, match="Rebuilding corrupt"):
        rebuilt = cache.get_or_build("thing", {"a": 1}, _builder(calls))
    assert len(calls) == 2
    cache.verify(rebuilt)


@pytest.mark.slow
def test_cache_root_that_is_a_file_is_a_clear_error(tmp_path, monkeypatch):
    file = tmp_path / "cache"
    file.write_text("not a folder")
    for root in (file, file / "below"):
        monkeypatch.setenv("PARCE_BENCH_CACHE", str(root))
        with pytest.raises(ConfigError, match=f"PARCE_BENCH_CACHE={root} .*{file} is a file"):
            ArtifactCache()
    result = run_main("task=list", cwd=tmp_path, env={**os.environ, "PARCE_BENCH_CACHE": str(file)})
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"parce_bench: error: PARCE_BENCH_CACHE={file} cannot be")
    assert file.read_text() == "not a folder"


def test_a_cache_folder_that_cannot_be_created_names_the_variable():
    # /proc takes no new folders, not even from root
    cache = ArtifactCache("/proc/parce_bench_cache")
    with pytest.raises(ConfigError, match="Cannot create the cache folder .*PARCE_BENCH_CACHE"):
        cache.get_or_build("dataset", {"a": 1}, lambda folder: None)


def test_a_killed_build_leaves_nothing_behind_for_the_next_one(tmp_path):
    cache = ArtifactCache(tmp_path)
    folder = cache.path("dataset", {"a": 1})
    leftover = folder.parent / f".{folder.name}.killed"  # what SIGKILL leaves of a build
    leftover.mkdir(parents=True)
    (leftover / "classifier.pt").write_bytes(b"half")
    built = cache.get_or_build("dataset", {"a": 1}, lambda f: (f / "x.txt").write_text("x"))
    assert (built / "x.txt").read_text() == "x" and not leftover.exists()


def test_artifacts_and_results_follow_the_umask_for_a_shared_cache(tmp_path):
    old = os.umask(0o022)
    try:
        cache = ArtifactCache(tmp_path)
        built = cache.get_or_build("dataset", {"a": 1}, lambda f: (f / "x.txt").write_text("x"))
        written = atomic_write_json(tmp_path / "results.json", {"status": "complete"})
    finally:
        os.umask(old)
    assert built.stat().st_mode & 0o777 == 0o755
    assert (built / "manifest.json").stat().st_mode & 0o777 == 0o644
    assert written.stat().st_mode & 0o777 == 0o644
