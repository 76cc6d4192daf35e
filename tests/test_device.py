"""The ``device`` option: resolving it, refusing CUDA where there is none, keeping CPU cache
keys, recording the device, and (where a GPU is present) every plugin on CUDA."""

import copy
import dataclasses
import json

import numpy as np
import pytest
import torch
from helpers import run_main

from parce_bench.device import DEVICES, device_key, device_of, resolve_device
from parce_bench.errors import ConfigError
from parce_bench.imageset import ImageSet
from parce_bench.interfaces import PerceptionModels
from parce_bench.models import Classifier
from parce_bench.registry import estimators, mappers
from parce_bench.training import models_config

pytestmark = pytest.mark.unit

HAS_CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA device")


def test_cpu_and_auto_resolve_to_a_torch_device():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if HAS_CUDA else "cpu")


@pytest.mark.skipif(HAS_CUDA, reason="the refusal is for machines without CUDA")
def test_cuda_without_cuda_is_a_one_line_error_that_says_what_to_use():
    with pytest.raises(ConfigError, match="no CUDA device") as caught:
        resolve_device("cuda")
    message = str(caught.value)
    assert "\n" not in message and "device=cpu" in message and "device=auto" in message


def test_an_unknown_device_name_lists_the_choices():
    with pytest.raises(ConfigError, match="auto, cpu, cuda"):
        resolve_device("gpu")
    assert DEVICES == ("auto", "cpu", "cuda")


def test_cpu_cache_keys_have_no_device_entry():
    # a CPU key keeps its layout of before the option; a GPU's results (other float
    # kernels) get keys of their own
    assert device_key(torch.device("cpu")) == {}
    assert device_key(torch.device("cuda")) == {"device": "cuda"}
    splits = {
        name: ImageSet(np.zeros((2, 16, 16, 3), np.uint8), np.array([0, 1]), ["a", "b"])
        for name in ("train", "holdout")
    }
    profile = _quick()
    cpu = models_config(profile, 0, splits)
    assert models_config(profile, 0, splits, torch.device("cpu")) == cpu
    assert "device" not in cpu
    cuda = models_config(profile, 0, splits, torch.device("cuda"))
    assert cuda == {**cpu, "device": "cuda"}


def _quick():
    from parce_bench.profile import load_profile

    return load_profile("quick")


def test_perception_models_report_and_change_their_device():
    net = Classifier(2, (16, 16))
    models = PerceptionModels(classifier=net, class_names=["a", "b"], image_size=(16, 16))
    assert models.device == torch.device("cpu") == device_of(net)
    assert models.to("cpu") is models
    assert device_of(torch.nn.ReLU()) == torch.device("cpu")  # no parameters: the CPU


@pytest.mark.skipif(HAS_CUDA, reason="the refusal is for machines without CUDA")
def test_the_command_line_refuses_cuda_before_any_work(tmp_path):
    result = run_main("task=data", "profile=quick", "device=cuda", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.strip()]
    assert errors == [errors[0]] and errors[0].startswith("parce_bench: error: device=cuda")
    assert not list(tmp_path.rglob("results.json"))  # refused before the task began


@pytest.mark.integration
def test_a_run_records_the_device_it_ran_on(tmp_path, models):
    result = run_main(
        "task=train", "profile=quick", "device=auto", f"hydra.run.dir={tmp_path}", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr[-2000:]
    recorded = json.loads((tmp_path / "results.json").read_text())["device"]
    assert recorded == ("cuda:0" if HAS_CUDA else "cpu")


# --- on a GPU ------------------------------------------------------------------------------
SHORT = {"epochs": 1, "min_steps": 10, "members": 2}


def _short(registry, name):
    fields = {field.name for field in dataclasses.fields(registry.get(name).Params)}
    return registry.create(name, **{k: v for k, v in SHORT.items() if k in fields})


@needs_cuda
@pytest.mark.integration
@pytest.mark.parametrize(
    ("kind", "name"),
    [("estimator", n) for n in estimators.names()] + [("mapper", n) for n in mappers.names()],
)
def test_every_plugin_fits_scores_saves_and_loads_on_cuda(kind, name, perception, tmp_path):
    models, train, holdout, images = perception
    registry = estimators if kind == "estimator" else mappers
    on_gpu = copy.deepcopy(models).to("cuda")
    cpu_plugin = _short(registry, name).fit(models, train, holdout)
    gpu_plugin = _short(registry, name).fit(on_gpu, train, holdout)
    output = "score" if kind == "estimator" else "map"
    cpu, gpu = (getattr(p, output)(images) for p in (cpu_plugin, gpu_plugin))
    assert gpu.dtype == np.float64 and gpu.shape == cpu.shape
    # other kernels, other last digits; a plugin that trains a network of its own may move
    # further, but its ranking of the frames stays close
    assert np.corrcoef(cpu.ravel(), gpu.ravel())[0, 1] > 0.9
    path = gpu_plugin.save(tmp_path / "plugin.pt")
    loaded = type(gpu_plugin).load(path, on_gpu)
    np.testing.assert_allclose(getattr(loaded, output)(images), gpu, rtol=1e-5, atol=1e-6)


@needs_cuda
@pytest.mark.integration
def test_networks_train_on_cuda_under_a_key_of_their_own(quick_dataset, quick_profile, tmp_path):
    from parce_bench.training import load_models

    models = load_models(quick_profile, 0, quick_dataset, tmp_path, device="cuda")
    assert models.device.type == "cuda"
    assert models.autoencoder is not None and device_of(models.inpainter).type == "cuda"
