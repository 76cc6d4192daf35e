import json

import pytest
from helpers import run_main

from parce_bench.errors import CorruptArtifactError
from parce_bench.run_folder import read_results, update_results

pytestmark = pytest.mark.unit


def test_sections_merge_and_config_is_stored(tmp_path):
    assert read_results(tmp_path) == {}
    update_results(tmp_path, {"overall": {"seconds_per_image": 0.1}})
    update_results(tmp_path, {"overall": {"correct_vs_ood": {"auroc": 0.9}}}, {"seed": 3})
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["overall"] == {"seconds_per_image": 0.1, "correct_vs_ood": {"auroc": 0.9}}
    assert data["config"] == {"seed": 3}


@pytest.mark.parametrize(
    ("text", "problem"),
    [('{"status": "compl', "is not valid JSON"), ("[1, 2]", "holds a JSON list, not an object")],
)
def test_a_corrupt_results_file_is_refused_and_kept(tmp_path, text, problem):
    (tmp_path / "results.json").write_text(text)
    for call in (lambda: read_results(tmp_path), lambda: update_results(tmp_path, {"a": 1})):
        with pytest.raises(CorruptArtifactError, match=f"results.json {problem}.*delete it"):
            call()
    assert (tmp_path / "results.json").read_text() == text  # nothing overwritten


@pytest.mark.slow
def test_a_run_into_a_folder_with_a_corrupt_results_file_is_one_clear_line(tmp_path):
    (tmp_path / "results.json").write_text('{"status": "compl')
    result = run_main(
        "task=evaluate",
        "profile=quick",
        "estimator=softmax",
        "mapper=none",
        f"hydra.run.dir={tmp_path}",
        cwd=tmp_path,
    )
    assert result.returncode == 2, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    (line,) = [x for x in result.stderr.splitlines() if x.startswith("parce_bench: error:")]
    assert f"{tmp_path / 'results.json'} is not valid JSON" in line
    assert "delete it, or run into a fresh folder" in line
    assert (tmp_path / "results.json").read_text() == '{"status": "compl'
