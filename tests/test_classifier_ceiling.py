"""docs/scripts/classifier_ceiling.py: the reference classifier against a deeper probe."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from parce_bench.training import accuracy

pytestmark = pytest.mark.integration

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "classifier_ceiling.py"


def _script():
    spec = importlib.util.spec_from_file_location("docs_classifier_ceiling", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_reference_row_is_the_main_jobs_classifier(quick_dataset, models, capsys):
    # the quick dataset and models of the test session: the script's reference classifier is
    # trained by the same recipe on the same threads, so it is the main job's, to the image
    [row] = _script().main(["--profile", "quick", "--seeds", "0", "--threads", "1"])
    assert row["reference"]["test"] == accuracy(models.classifier, quick_dataset["test"])
    assert row["reference"]["train"] == accuracy(models.classifier, quick_dataset["train"])
    assert 1 <= row["probe"]["epochs"] <= 4  # the quick profile's epochs
    confusion = np.asarray(row["confusion"])
    assert confusion.sum() == len(quick_dataset["test"]) == row["test_images"]
    assert np.trace(confusion) / confusion.sum() == pytest.approx(row["probe"]["test"])
    printed = capsys.readouterr().out
    assert "seed 0 probe" in printed and "confusion (rows: true class" in printed


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--image-size", "96-128"], "--image-size takes HxW"),
        (["--image-size", "100x128"], "multiples of 8"),
        (["--profile", "nope"], "Unknown profile 'nope'"),
        (["--profile", "quick", "--id-images", "3"], "use profile.id_images ≥"),
    ],
)
def test_user_mistakes_end_in_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as ended:
        _script().main(argv)
    assert ended.value.code == 2
    error = capsys.readouterr().err
    assert message in error and "Traceback" not in error
