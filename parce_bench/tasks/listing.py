"""``task=list``: every selectable name, one ``kind name`` per line."""

from __future__ import annotations

from omegaconf import DictConfig

from parce_bench.app import known_names


def run(cfg: DictConfig, ctx: object) -> list[str]:
    """Print every selectable name: plugins, presets and tasks, one ``<group> <name>`` a line."""
    lines = [
        f"{kind} {name}"
        for kind in ("estimator", "mapper", "planner", "scenario", "profile", "task")
        for name in known_names(kind)
    ]
    print("\n".join(lines))
    return lines
