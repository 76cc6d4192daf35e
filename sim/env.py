"""The Gymnasium environment: a Husky driving through a lunar scenario.

``make_env("astro1", camera_every=20)`` or ``gymnasium.make("parce_bench/LunarNav-v0",
scenario="astro1")``.

* **Observation**: ``{"image": uint8 (H, W, 3), "state": float32 [x, y, θ, v, ω]}``; the image
  is the latest camera frame (rendered every ``camera_every`` steps, or on
  :meth:`LunarNavEnv.render_camera`).
* **Action**: ``(v, ω)`` in a Box ``[-0.4, -0.4]..[0.8, 0.4]`` (m/s, rad/s); the paper drives
  with v ∈ [0, 0.8]; negative v lets the safe manoeuvre back up at half speed.
* **Step**: 0.1 s of simulated time (10 Hz control), ``physics_hz / 10`` physics sub-steps.
* **Reward**: metres of progress towards the current waypoint (a convenience; the benchmark
  scores episodes by their outcome).
* **Episode end**: reaching the last waypoint or rolling over → ``terminated``; the time limit
  → ``truncated``. A collision is reported in ``info`` and the episode goes on (as in the paper).
* **info**: ``collision`` (rover touched an obstacle during this step), ``rollover``,
  ``waypoint_index``, ``goal`` (x, y of the current waypoint), ``distance_to_goal``,
  ``unfamiliar_mask`` (bool (H, W) of the latest frame), ``sim_time``, ``frame_fresh``.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from parce_bench.camera import DEFAULT_IMAGE_SIZE, CameraModel
from parce_bench.errors import ConfigError
from parce_bench.params import check_field_types
from parce_bench.sim.rendering import Frame, RenderConfig, object_mask
from parce_bench.sim.rover import Rover, RoverConfig
from parce_bench.sim.scenarios import Scenario, load_scenario
from parce_bench.sim.terrain import Terrain, TerrainConfig, generate_terrain
from parce_bench.sim.world import World

CONTROL_DT = 0.1
ACTION_LOW = np.array([-0.4, -0.4], dtype=np.float32)
ACTION_HIGH = np.array([0.8, 0.4], dtype=np.float32)


#: A scenario's route and obstacles stay at least this far (m) inside the world's edge.
ROUTE_MARGIN_M = 2.0

#: The simulator's nested option groups and their dataclasses.
NESTED_OPTIONS = {"terrain": TerrainConfig, "render": RenderConfig, "rover": RoverConfig}


@dataclass(frozen=True)
class SimConfig:
    """Everything about the simulation that is not the scenario.

    Attributes:
        image_height, image_width: camera image size (the CameraModel's, unless a camera is
            passed explicitly).
        camera_every: control steps between camera frames (1 = every step); None = only
            when :meth:`LunarNavEnv.render_camera` is called (the navigation runner renders
            a frame only when it replans).
        physics_hz: physics rate; 0.1 s steps run ``physics_hz / 10`` sub-steps.
        gravity: m/s² (Earth's: the Husky's motors and friction are tuned for it).
        start_jitter_m, start_jitter_deg: random offset of the start pose drawn at each
            ``reset(seed=...)`` (0 = always the scenario's exact start).
        rover_visuals: load the Husky's meshes. The mast camera never sees the rover (tested),
            so they only cost render time; turn on for third-person views.
        terrain, render, rover: the world's shape, the renderer's light, the drive.
    """

    image_height: int = DEFAULT_IMAGE_SIZE[0]
    image_width: int = DEFAULT_IMAGE_SIZE[1]
    camera_every: int | None = 1
    physics_hz: int = 50
    gravity: float = 9.81
    start_jitter_m: float = 0.0
    start_jitter_deg: float = 0.0
    rover_visuals: bool = False
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    rover: RoverConfig = field(default_factory=RoverConfig)

    def __post_init__(self) -> None:
        # "96" for 96 would fail deep inside the camera model
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        check_field_types(type(self), values, "")
        for name, cls in NESTED_OPTIONS.items():
            nested = values[name]
            if not isinstance(nested, cls):
                raise ConfigError(
                    f"{name} must be a {cls.__name__} or a dict of its fields, got {nested!r}."
                )
            fields = {f.name: getattr(nested, f.name) for f in dataclasses.fields(cls)}
            check_field_types(cls, fields, f"{name}.")
        if not self.gravity > 0:
            raise ConfigError(
                f"gravity is the magnitude of the pull (m/s², 9.81 on Earth), got {self.gravity}."
            )
        if self.start_jitter_m < 0 or self.start_jitter_deg < 0:
            raise ConfigError("start_jitter_m and start_jitter_deg must be ≥ 0.")
        if self.start_jitter_m >= self.terrain.size_m / 4:
            raise ConfigError(
                f"start_jitter_m={self.start_jitter_m} would start the rover far from its "
                f"route in a {self.terrain.size_m} m world; keep it below a quarter of size_m."
            )
        if self.camera_every is not None and self.camera_every < 1:
            raise ConfigError(
                f"camera_every must be ≥ 1 (steps between frames) or None (frames only on "
                f"render_camera()), got {self.camera_every}."
            )
        if self.physics_hz < 10 or self.physics_hz % 10:
            raise ConfigError(f"physics_hz must be a multiple of 10 (≥ 10), got {self.physics_hz}.")


def check_reach(scenario: Scenario, terrain: TerrainConfig) -> None:
    """Refuse a scenario whose start, waypoints or obstacles lie beyond the drivable terrain
    (:data:`ROUTE_MARGIN_M` from its edge), naming the scenario and the terrain size."""
    half = terrain.size_m / 2 - ROUTE_MARGIN_M
    reach = np.abs(scenario.keep_clear_points()).max()
    if reach > half:
        raise ConfigError(
            f"scenario '{scenario.name}' reaches {reach:.1f} m from the world's centre, "
            f"but terrain size_m={terrain.size_m} keeps only ±{half:.1f} m "
            f"drivable ({ROUTE_MARGIN_M:g} m from the edge): enlarge the terrain."
        )


@functools.lru_cache(maxsize=8)
def scenario_terrain(config: TerrainConfig, scenario: Scenario) -> Terrain:
    """The terrain under a scenario (cached: several envs of one scenario share it)."""
    return generate_terrain(config, scenario.terrain_seed, scenario.keep_clear_points())


class LunarNavEnv(gym.Env):
    """A Husky rover navigating a lunar scenario (see the module docstring).

    Attributes:
        scenario: the :class:`~parce_bench.sim.scenarios.Scenario`.
        camera: the :class:`~parce_bench.camera.CameraModel` that renders the images.
        rover_length, rover_width: the Husky's collision-geometry extent (m).
        terrain: the world surface (``terrain.class_map``, ``terrain.extent`` for plots).
        obstacle_footprints: ``(K, 4, 2)`` corners of each obstacle's ground footprint.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario = "astro1",
        config: SimConfig | None = None,
        camera: CameraModel | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.config = config or SimConfig()
        # anything but a Scenario is looked up by name: None or a dict gets the known names
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario.validate()
        self.camera = camera or CameraModel(
            width=self.config.image_width, height=self.config.image_height
        )
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        self.render_mode = render_mode
        check_reach(self.scenario, self.config.terrain)
        self.terrain = scenario_terrain(self.config.terrain, self.scenario)
        self.world = World(self.terrain, self.config.render, self.config.gravity)
        self.world.client.setPhysicsEngineParameter(fixedTimeStep=1.0 / self.config.physics_hz)
        self.obstacle_ids = [self.world.add_object(o) for o in self.scenario.obstacles]
        self._obstacle_set = frozenset(self.obstacle_ids)
        self.obstacle_footprints = np.array([o.footprint() for o in self.scenario.obstacles])
        self.rover = Rover(self.world.client, self.config.rover, self.config.rover_visuals)
        self.rover_length, self.rover_width = self.rover.length, self.rover.width

        h, w = self.camera.height, self.camera.width
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8),
                "state": spaces.Box(-np.inf, np.inf, shape=(5,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self._substeps = self.config.physics_hz // 10
        self._frame: Frame | None = None
        self._unfamiliar: np.ndarray | None = None
        self._steps = 0
        self._waypoint = 0
        self._distance: float | None = None  # to the current waypoint; None until reset()
        self._closed = False

    # --- gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._check_open()
        super().reset(seed=seed)
        x, y, heading_deg = self.scenario.start
        x += self.np_random.uniform(-1, 1) * self.config.start_jitter_m
        y += self.np_random.uniform(-1, 1) * self.config.start_jitter_m
        heading_deg += self.np_random.uniform(-1, 1) * self.config.start_jitter_deg
        ground = float(self.terrain.height_at(np.array([x, y])))
        # Drop from just above the ground and let the suspension settle before time starts.
        self.rover.place(x, y, ground + 0.05, float(np.radians(heading_deg)))
        for _ in range(self.config.physics_hz // 2):
            self.world.client.stepSimulation()
        self._steps = 0
        self._waypoint = 0
        self._distance = self._distance_to_goal()
        self.render_camera()
        return self._observation(), self._info(collision=False, fresh=True)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._check_open()
        if self._distance is None:
            raise gym.error.ResetNeeded("Call env.reset() before env.step().")
        try:
            values = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):  # a string, a dict, ...: numpy's message names no fix
            values = None
        if values is None or values.shape != (2,) or not np.all(np.isfinite(values)):
            raise ValueError(f"action must be two finite numbers (v, ω), got {action!r}.")
        v, omega = np.clip(values, ACTION_LOW, ACTION_HIGH)
        self.rover.drive(float(v), float(omega))
        collision = False
        for _ in range(self._substeps):
            self.world.client.stepSimulation()
            # the state update() reads after the last sub-step is the step's final state
            state = self.rover.update(1.0 / self.config.physics_hz)
            collision = collision or self.rover.touching(self._obstacle_set)
        self._steps += 1

        distance = self._distance_to_goal(state)
        reward = self._distance - distance
        terminated = False
        if distance < self.scenario.goal_radius:
            if self._waypoint + 1 >= len(self.scenario.waypoints):
                terminated = True
            else:
                self._waypoint += 1
                distance = self._distance_to_goal(state)
        self._distance = distance
        rollover = self.rover.rolled_over()
        terminated = terminated or rollover
        truncated = (not terminated) and self.sim_time >= self.scenario.time_limit - 1e-9
        every = self.config.camera_every
        fresh = every is not None and self._steps % every == 0
        if fresh:
            self.render_camera()
        info = self._info(collision=collision, fresh=fresh)
        info["rollover"] = rollover
        return self._observation(state), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The latest camera frame (``render_mode="rgb_array"``)."""
        return None if self._frame is None else self._frame.rgb.copy()

    def close(self) -> None:
        self._closed = True
        self.world.close()

    def _check_open(self) -> None:
        # The rover keeps the disconnected client: PyBullet's own error would name no fix.
        if self._closed:
            raise gym.error.ClosedEnvironmentError(
                "the env is closed; create a new one with make_env(...)."
            )

    # --- extras -----------------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return round(self._steps * CONTROL_DT, 6)

    def render_camera(self) -> Frame:
        """Render the mast camera now; the observation carries this frame from now on."""
        self._check_open()
        position, rotation = self.rover.pose()
        self._frame = self.world.render(self.camera, position, rotation)
        # once per frame, not once per control step (the info of every step carries it)
        self._unfamiliar = object_mask(self._frame, self.obstacle_ids)
        return self._frame

    @property
    def unfamiliar_mask(self) -> np.ndarray:
        """Exact unfamiliar-pixel mask ``(H, W)`` of the latest frame (True = an obstacle)."""
        if self._unfamiliar is None:
            raise RuntimeError("No frame rendered yet; call reset() first.")
        return self._unfamiliar.copy()

    @property
    def frame(self) -> Frame | None:
        """The latest rendered :class:`~parce_bench.sim.rendering.Frame` (with depth, seg)."""
        return self._frame

    @property
    def goal(self) -> np.ndarray:
        """(x, y) of the current waypoint."""
        return np.array(self.scenario.waypoints[self._waypoint], dtype=np.float64)

    def _distance_to_goal(self, state: np.ndarray | None = None) -> float:
        state = self.rover.state() if state is None else state
        return float(np.linalg.norm(state[:2] - self.goal))

    def _observation(self, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        state = self.rover.state() if state is None else state
        return {"image": self._frame.rgb.copy(), "state": state}

    def _info(self, collision: bool, fresh: bool) -> dict[str, Any]:
        return {
            "collision": bool(collision),
            "rollover": False,
            "waypoint_index": self._waypoint,
            "goal": self.goal,
            "distance_to_goal": self._distance,
            "unfamiliar_mask": self.unfamiliar_mask,
            "sim_time": self.sim_time,
            "frame_fresh": bool(fresh),
        }


def _checked(cls: type, values: dict[str, Any], where: str) -> Any:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"Unknown {where} option(s) {unknown}; allowed: {sorted(known)}.")
    try:
        if cls is not SimConfig:  # types first: a range check would compare "60" with 0
            check_field_types(cls, values, f"{where.removeprefix('simulator ')}.")
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ConfigError(str(error)) from None


def sim_config(**overrides: Any) -> SimConfig:
    """A :class:`SimConfig` with ``overrides``; unknown keys fail with the allowed ones.

    ``terrain``, ``render`` and ``rover`` take their dataclass or a dict of its fields.
    """
    for key, cls in NESTED_OPTIONS.items():
        if isinstance(overrides.get(key), dict):
            overrides[key] = _checked(cls, overrides[key], f"simulator {key}")
    return _checked(SimConfig, overrides, "simulator")


def make_env(
    scenario: str | Scenario = "astro1",
    camera: CameraModel | None = None,
    render_mode: str | None = None,
    **overrides: Any,
) -> LunarNavEnv:
    """Create the environment of a scenario (a name from ``conf/scenario/`` or a Scenario).

    Args:
        scenario: scenario name or :class:`~parce_bench.sim.scenarios.Scenario`.
        camera: a camera model; by default ``CameraModel(width=image_width,
            height=image_height)``.
        render_mode: None or ``"rgb_array"``.
        **overrides: fields of :class:`SimConfig` (e.g. ``camera_every=20``,
            ``image_height=48, image_width=64``).
    """
    return LunarNavEnv(scenario, sim_config(**overrides), camera, render_mode)
