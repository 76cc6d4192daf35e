"""``task=report`` — not built yet (issue #6)."""

from __future__ import annotations

from omegaconf import DictConfig

from parce_bench.tasks import NotBuiltError


def run(cfg: DictConfig, ctx: object) -> None:
    raise NotBuiltError("task=report is not built yet (tracked in issue #6).")
