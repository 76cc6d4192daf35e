"""The perception side of a run: data, trained models and the fitted estimator and mapper.

:func:`prepare_perception` is shared by ``task=evaluate`` and ``task=navigate``: it loads
(or builds) the dataset and the models, creates the estimator and mapper named in
``run.estimator`` / ``run.mapper``, fits them and caches the fitted state through the plugins'
own ``save`` / ``load``, under a key of their parameters and the models'.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from parce_bench.cache import ArtifactCache, code_identity, config_hash
from parce_bench.errors import ConfigError
from parce_bench.imageset import SPLITS, ImageSet
from parce_bench.interfaces import OverallEstimator, PerceptionModels, RegionalMapper
from parce_bench.training import load_models, models_config

log = logging.getLogger("parce_bench")

if TYPE_CHECKING:
    from parce_bench.run import PluginConfig, RunConfig, RunContext

#: Bump when fitting changes in a way that old cached fits must not be reused.
FIT_VERSION = 2  # 2: PaRCE overall records its holdout accuracy


@dataclass
class Perception:
    """Everything a task needs to score images.

    Attributes:
        splits: ``train``, ``holdout``, ``test`` (ID) and ``ood`` image sets.
        models: the trained networks.
        estimator: the fitted overall estimator (None when not asked for).
        mapper: the fitted regional mapper (None when not asked for).
    """

    splits: dict[str, ImageSet]
    models: PerceptionModels
    estimator: OverallEstimator | None
    mapper: RegionalMapper | None


def fit_cached(
    plugin: Any,
    name: str,
    models: PerceptionModels,
    splits: dict[str, ImageSet],
    cache: ArtifactCache,
    models_key: str,
) -> Any:
    """Fit ``plugin`` on train/holdout, or load the fit cached for the same models and params.

    A ValueError of the fit is the plugin's check of a parameter against the models or data
    (e.g. PaDiM's ``channels`` above the network's, or pytorch-ood's own ``k`` check), raised
    as a :class:`ConfigError`; its traceback is logged at debug level
    (``hydra.verbose=parce_bench``), in case it was a bug instead.
    """
    kind = "mapper" if isinstance(plugin, RegionalMapper) else "estimator"

    def fit() -> Any:
        try:
            return plugin.fit(models, splits["train"], splits["holdout"])
        except ConfigError:
            raise
        except ValueError as error:
            log.debug("The %s's fit raised:", kind, exc_info=True)
            raise ConfigError(f"Bad value in '{kind}' for these models: {error}") from error

    if not plugin.requires_fit:
        return fit()
    config = {
        "version": FIT_VERSION,
        "kind": kind,
        "name": name,
        "params": asdict(plugin.params),
        "models": models_key,
        # the plugin's own code: an edited plugin is fitted again, not read from the cache
        "code": code_identity(type(plugin).__module__),
    }

    def build(folder: Path) -> None:
        fit().save(folder / "plugin.pt")

    folder = cache.get_or_build(f"fitted_{kind}", config, build)
    return type(plugin).load(folder / "plugin.pt", models)


def load_splits_for(run: RunConfig, ctx: RunContext) -> dict[str, ImageSet]:
    """The run's dataset (``seed``, ``data_dir``, ``data_labels``; built on first use)."""
    from parce_bench.data import dataset_from_config

    return dataset_from_config(run, ctx.cache, ctx.data_workers)


def prepare_perception(
    run: RunConfig,
    ctx: RunContext,
    splits: dict[str, ImageSet] | None = None,
    *,
    need_estimator: bool = True,
    need_mapper: bool = True,
) -> Perception:
    """Data, models, fitted estimator and mapper of the run (``splits`` overrides the data);
    ``need_estimator`` / ``need_mapper`` False leave that plugin unfitted and None (a planner
    that reads only one of the two)."""
    if splits is None:
        splits = load_splits_for(run, ctx)
    missing = set(SPLITS) - set(splits)
    if missing:
        raise ValueError(f"The dataset lacks split(s) {sorted(missing)}.")
    models = load_models(run.profile, run.seed, splits, ctx.cache, ctx.device)
    # the fits' key holds the models' (and with it the device: a GPU fit is another fit)
    key = config_hash(models_config(run.profile, run.seed, splits, ctx.device))

    def fitted(choice: PluginConfig | None, needed: bool) -> Any:
        if not needed or choice is None:
            return None
        return fit_cached(choice.make(), choice.name, models, splits, ctx.cache, key)

    return Perception(
        splits=splits,
        models=models,
        estimator=fitted(run.estimator, need_estimator),
        mapper=fitted(run.mapper, need_mapper),
    )
