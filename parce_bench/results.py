"""``results.json``: the machine-readable contract of a run folder (DESIGN §6).

Tasks add their sections (``overall``, ``regional``, ``navigation``, ...) with
:func:`update_results`; the composed config is always stored under ``config``. Writes are
atomic, so a killed run never leaves half a file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from parce_bench.cache import atomic_write_json

RESULTS_FILE = "results.json"


def read_results(folder: str | Path) -> dict[str, Any]:
    """The results of a run folder ({} when it has none yet)."""
    path = Path(folder) / RESULTS_FILE
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def update_results(
    folder: str | Path, sections: dict[str, Any], cfg: DictConfig | None = None
) -> Path:
    """Merge ``sections`` into ``<folder>/results.json`` (one level deep) and store ``cfg``."""
    results = read_results(folder)
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(results.get(key), dict):
            results[key].update(value)
        else:
            results[key] = value
    if cfg is not None:
        results["config"] = OmegaConf.to_container(cfg, resolve=True)
    return atomic_write_json(Path(folder) / RESULTS_FILE, results)
