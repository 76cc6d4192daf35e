"""The run's typed config and context: what every task gets.

:class:`RunConfig` is the schema of ``conf/config.yaml`` (stored in Hydra's ConfigStore as
``run_config``): every top-level default is written here once. At the task boundary
:func:`load_run_config` checks the composed config once and turns it into dataclasses — the
profile, the navigation node, each chosen plugin as a :class:`PluginConfig`, the scenarios
— so no raw Hydra config travels through the code. :class:`RunContext` holds the run folder
and the artifact cache.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import torch
from omegaconf import DictConfig, OmegaConf

from parce_bench.cache import ArtifactCache
from parce_bench.config import to_dataclass
from parce_bench.data import LABELLINGS, check_data_options
from parce_bench.device import DEVICES
from parce_bench.errors import (
    ConfigError,
    UnknownNameError,
    unknown_keys_message,
    unknown_name_message,
)
from parce_bench.interfaces import Plugin
from parce_bench.navigation.config import NavigationConfig
from parce_bench.params import bounded, check_field_types, check_params, group, one_of
from parce_bench.profile import ProfileConfig
from parce_bench.registry import REGISTRIES, Registry

#: Tasks of ``python -m parce_bench task=<name>``, each a module with ``run(run, ctx)``.
TASKS: dict[str, str] = {
    "list": "parce_bench.tasks.listing",
    "data": "parce_bench.tasks.data",
    "train": "parce_bench.tasks.train",
    "evaluate": "parce_bench.tasks.evaluate",
    "navigate": "parce_bench.tasks.navigate",
    "report": "parce_bench.tasks.report",
    "pipeline": "parce_bench.tasks.pipeline",
}
#: torch intra-op threads beyond this many per core only oversubscribe the CPU (and a huge
#: count makes torch allocate per-thread buffers until memory runs out).
MAX_THREADS_PER_CORE = 4
#: The plugin kinds a run chooses, in the order the config lists them.
PLUGINS = ("estimator", "mapper", "planner")


@dataclass
class RunConfig:
    """The composed config of ``python -m parce_bench`` (its defaults).

    Attributes:
        task: ``list | data | train | evaluate | navigate | report | pipeline``.
        seed: seeds data generation, the splits, training and the trials.
        trials: navigation trials per scenario; None = the profile's ``trials``.
        torch_threads: torch intra-op threads (written beside every timing); None = 2 for a
            single run, 1 per job in a ``-m`` sweep (one job per core).
        device: where the networks train, fit, score and map: ``auto`` (CUDA when torch
            finds it, else the CPU), ``cpu`` or ``cuda`` (:mod:`parce_bench.device`). Data
            loading and the simulator stay on the CPU.
        data_workers: processes that render the simulator's images; None = one per core
            for a single run, 1 per job in a ``-m`` sweep. The images are the same for any
            number (:class:`~parce_bench.sim.dataset.DatasetGenerator`).
        data_dir: a folder of your own images instead of the simulator's
            (:mod:`parce_bench.data.folder`); None = render them.
        data_labels: ``simulator`` (exact ground-truth classes) or ``clusters`` (k-means).
        sweep_dir: for ``task=report``, the multirun folder to aggregate.
        profile: image size and counts (the ``profile`` group).
        navigation: how trials run.
        estimator, mapper, planner: the chosen plugins' nodes (``name`` + parameters); a
            :class:`PluginConfig` each once loaded.
        scenario: the ``scenario`` node (a scenario, or ``names``); a list of
            :class:`~parce_bench.sim.scenarios.Scenario` once loaded.

    A loaded config also has ``composed``: the composed config as plain data, which
    results.json records and a rerun compares.
    """

    composed: ClassVar[dict[str, Any]] = {}  # set per instance by load_run_config

    task: str = "pipeline"
    seed: int = bounded(0, ge=0, lt=2**32)
    trials: int | None = bounded(None, ge=1, le=100_000)
    torch_threads: int | None = bounded(None, ge=1, le=4096)
    device: str = one_of("auto", DEVICES)
    data_workers: int | None = bounded(None, ge=1, le=1024)
    data_dir: str | None = None
    data_labels: str = one_of("simulator", LABELLINGS)
    sweep_dir: str | None = None
    profile: ProfileConfig = group(ProfileConfig)
    navigation: NavigationConfig = group(NavigationConfig)
    estimator: Any = None
    mapper: Any = None
    planner: Any = None
    scenario: Any = None

    def relations(self) -> dict[str, tuple[bool, str]]:
        cores = os.cpu_count() or 1
        most = MAX_THREADS_PER_CORE * cores
        threads = self.torch_threads is None or self.torch_threads <= most
        rule = f"≤ {most} ({MAX_THREADS_PER_CORE} per core of this machine's {cores})"
        return {"torch_threads": (threads, rule)}


def top_level_keys() -> list[str]:
    """The keys a run config takes at the top level."""
    return [f.name for f in dataclasses.fields(RunConfig)]


@dataclass(frozen=True)
class PluginConfig:
    """One chosen plugin: its kind, registry name and checked parameters.

    Attributes:
        kind: ``"estimator"``, ``"mapper"`` or ``"planner"``.
        name: its registry name.
        params: its ``Params`` dataclass, checked.
    """

    kind: str
    name: str
    params: Any

    @classmethod
    def from_node(cls, kind: str, node: dict[str, Any] | None) -> PluginConfig:
        """The plugin a config node names (``name`` + its Params fields), checked."""
        registry: Registry = REGISTRIES[kind]
        data = dict(node or {})
        if "name" not in data:
            raise ConfigError(
                f"'{kind}' has no name; choose one with {kind}=<name> "
                f"({', '.join(registry.names())})."
            )
        name = data.pop("name")
        plugin = registry.get(str(name))
        params = to_dataclass(data, plugin.Params, kind)  # types, here
        check_params(params, kind)  # and the declared ranges
        return cls(kind, str(name), params)

    def make(self) -> Plugin:
        """A new, unfitted instance; it remembers the name it was created under."""
        plugin = REGISTRIES[self.kind].get(self.name)(self.params)
        plugin.registry_name = self.name
        return plugin

    def as_dict(self) -> dict[str, Any]:
        """``{"name": ..., **parameters}``, as the config spells it."""
        return {"name": self.name, **dataclasses.asdict(self.params)}


def load_run_config(cfg: DictConfig | dict[str, Any]) -> RunConfig:
    """Check a composed config once and turn it into a :class:`RunConfig` of dataclasses.

    Refuses, with one line naming the key: unknown top-level keys, a bad profile or
    navigation value, a bad setting, an unknown task, a plugin's bad parameter, an unknown
    scenario, and ``data_dir`` / ``data_labels`` that name no image folder.
    """
    data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg
    data = {key: value for key, value in dict(data).items() if key != "hydra"}
    known = top_level_keys()
    unknown = sorted(set(data) - set(known))
    if unknown:  # +trails=3
        raise ConfigError(unknown_keys_message(unknown, "", known))
    task = data.get("task", "pipeline")
    if task not in TASKS:
        raise UnknownNameError(unknown_name_message("task", task, sorted(TASKS)))
    nodes = {"profile": ProfileConfig, "navigation": NavigationConfig}
    typed = {key: to_dataclass(data.get(key), cls, key) for key, cls in nodes.items()}
    settings = {key: data[key] for key in known if key in data and key not in (*nodes, *PLUGINS)}
    for key in ("data_dir", "sweep_dir"):  # a folder named by a number (data_dir=2026)
        if isinstance(settings.get(key), int) and not isinstance(settings[key], bool):
            settings[key] = str(settings[key])
    check_field_types(RunConfig, settings, "")
    run = RunConfig(**settings, **typed)
    run.composed = data
    check_params(run, "")
    run.estimator, run.mapper, run.planner = (
        None if data.get(kind) is None else PluginConfig.from_node(kind, data[kind])
        for kind in PLUGINS
    )
    if task not in ("list", "report"):
        check_data_options(run.data_dir, run.data_labels)
    if data.get("scenario") is not None:
        from parce_bench.sim.scenarios import scenarios_from_config

        run.scenario = scenarios_from_config(data["scenario"])
    return run


@dataclass
class RunContext:
    """What every task gets besides the config: the run folder, the artifact cache, the
    number of processes that render images (``data_workers``, resolved) and the device the
    networks run on (``device``, resolved)."""

    output_dir: Path
    cache: ArtifactCache
    data_workers: int = 1
    device: torch.device = dataclasses.field(default_factory=lambda: torch.device("cpu"))
