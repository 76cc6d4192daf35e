"""The PyBullet lunar simulator: terrain, assets, rover, camera rendering, scenarios, env.

Importing this package registers the Gymnasium id ``parce_bench/LunarNav-v0``::

    from parce_bench.sim import make_env
    env = make_env("astro1", camera_every=20)
    obs, info = env.reset(seed=0)
"""

import gymnasium as gym

from parce_bench.sim.native_output import native_output_silenced

with native_output_silenced():  # PyBullet prints its build time on import
    import pybullet  # noqa: F401

from parce_bench.sim.env import LunarNavEnv, SimConfig, make_env
from parce_bench.sim.scenarios import Scenario, load_scenario, scenario_names, scenarios_from_config
from parce_bench.sim.terrain import CLASS_NAMES, TerrainConfig

ENV_ID = "parce_bench/LunarNav-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="parce_bench.sim.env:make_env")

__all__ = [
    "CLASS_NAMES",
    "ENV_ID",
    "LunarNavEnv",
    "Scenario",
    "SimConfig",
    "TerrainConfig",
    "load_scenario",
    "make_env",
    "scenario_names",
    "scenarios_from_config",
]
