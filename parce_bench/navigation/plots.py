"""Pictures of navigation: trajectories over the scenario map, and a replay of planning.

* :func:`plot_trajectories`: top-down view of a scenario — terrain classes, obstacle
  footprints, start and waypoints — with every trial's path, one panel per planner.
* :func:`write_planning_gif`: one frame per replan, like the paper's planning figure: camera
  frame, competency map, the sampled paths coloured by their minimum competency, and the
  paths the planner kept with the chosen one highlighted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import imageio.v2 as imageio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from parce_bench.camera import CameraModel  # noqa: E402
from parce_bench.planners.projection import to_rover_frame  # noqa: E402

if TYPE_CHECKING:
    from parce_bench.navigation.episode import PlanningFrame
    from parce_bench.navigation.trial_log import TrialResult


@dataclass
class Scene:
    """What a top-down plot shows of a scenario.

    Attributes:
        name: scenario name.
        extent: (x_min, x_max, y_min, y_max) of the map in metres.
        background: the terrain's surface colours ``(rows, cols, 3)``, row 0 at y_min.
        obstacles: ground footprints ``(k, 2)`` of the unfamiliar objects.
        start: (x, y); waypoints: ``(n, 2)``; goal_radius: waypoint radius (m).
    """

    name: str
    extent: tuple[float, float, float, float]
    start: tuple[float, float]
    waypoints: np.ndarray
    goal_radius: float
    obstacles: list[np.ndarray] = field(default_factory=list)
    background: np.ndarray | None = None


def scene_of(sim: Any) -> Scene:
    """The :class:`Scene` of a simulator env (``env.unwrapped``)."""
    scenario = sim.scenario
    return Scene(
        name=scenario.name,
        extent=sim.terrain.extent,
        start=tuple(scenario.start[:2]),
        waypoints=np.asarray(scenario.waypoints, dtype=np.float64),
        goal_radius=scenario.goal_radius,
        obstacles=list(sim.obstacle_footprints),
        background=sim.terrain.texture,
    )


OUTCOME_COLOURS = {"success": "tab:green", "timeout": "tab:orange", "rollover": "tab:purple"}


def plot_trajectories(
    path: str | Path, scene: Scene, trials_by_planner: dict[str, list[TrialResult]]
) -> Path:
    """One panel per planner: the scene and every trial's trajectory, coloured by outcome.

    Black crosses mark where contacts with an obstacle began.
    """
    names = sorted(trials_by_planner)
    fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.4), squeeze=False)
    points = np.concatenate(
        [np.asarray(t.trajectory) for trials in trials_by_planner.values() for t in trials]
        + [scene.waypoints, np.asarray([scene.start])]
    )
    lo, hi = points.min(axis=0) - 3.0, points.max(axis=0) + 3.0
    for ax, name in zip(axes[0], names, strict=True):
        if scene.background is not None:
            ax.imshow(scene.background, extent=scene.extent, origin="lower", alpha=0.7)
        for footprint in scene.obstacles:
            ax.add_patch(Polygon(footprint, closed=True, color="tab:red", alpha=0.8))
        for trial in trials_by_planner[name]:
            xy = np.asarray(trial.trajectory)
            colour = OUTCOME_COLOURS.get(trial.outcome, "k")
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.2, alpha=0.8)
            for x, y in trial.collision_points:
                ax.plot(x, y, marker="x", color="k", ms=7, mew=2)
        for i, (x, y) in enumerate(scene.waypoints):
            ax.add_patch(plt.Circle((x, y), scene.goal_radius, fill=False, color="tab:blue"))
            ax.annotate(str(i + 1), (x, y), color="tab:blue", ha="center", va="center")
        ax.plot(*scene.start, marker="o", color="k")
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect="equal", xlabel="x (m)")
        n_success = sum(t.success for t in trials_by_planner[name])
        n_collision = sum(t.collision for t in trials_by_planner[name])
        total = len(trials_by_planner[name])
        ax.set_title(f"{name}\n{n_success}/{total} success, {n_collision}/{total} collided")
    axes[0][0].set_ylabel("y (m)")
    fig.suptitle(f"{scene.name} (green: success, orange: timeout, x: collided)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def _paths_in_image(camera: CameraModel, frame: PlanningFrame) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``(N, K + 1, 2)`` of the sampled paths and which are in front.

    Points below the image (the ground just ahead of the rover) are kept: the axes clip them,
    so short paths still show where they head.
    """
    paths = frame.plan.diagnostics.paths
    uv, in_front = camera.project_ground_points(to_rover_frame(paths[..., :2], frame.state))
    return uv, in_front


def write_planning_gif(
    path: str | Path, frames: list[PlanningFrame], camera: CameraModel, fps: float = 2.0
) -> Path:
    """An animated GIF, one frame per replan: image, map, sampled paths, kept paths.

    One figure is laid out once; its images, lines and titles are updated per frame.
    """
    # laying out four new axes for every frame cost more than driving a short trial
    if not frames:
        raise ValueError("write_planning_gif needs at least one frame.")
    colour_map = plt.get_cmap("RdYlBu")
    blank = np.ones(frames[0].image.shape[:2])
    fig, axes = plt.subplots(1, 4, figsize=(12, 2.8))
    camera_image = axes[0].imshow(frames[0].image)
    axes[0].set_title("camera")
    competency = axes[1].imshow(blank, cmap="RdYlBu", vmin=0, vmax=1)
    backdrops = [ax.imshow(frames[0].image, alpha=0.6) for ax in axes[2:]]
    sampled = LineCollection([], linewidths=0.8)
    kept_paths = LineCollection([], colors="tab:blue", linewidths=0.8)
    axes[2].add_collection(sampled)
    axes[3].add_collection(kept_paths)
    (chosen_path,) = axes[3].plot([], [], color="tab:green", lw=2.5)
    axes[2].set_title("sampled paths (min competency)")
    for ax in axes:
        ax.set(xlim=(0, camera.width), ylim=(camera.height, 0), xticks=[], yticks=[])
    axes[1].set_title("competency map (not needed)")  # the longest title: laid out for it
    axes[3].set_title("kept paths — SAFE RESPONSE")
    fig.tight_layout()

    images = []
    for frame in frames:
        found = frame.plan.diagnostics
        camera_image.set_data(frame.image)
        for backdrop in backdrops:
            backdrop.set_data(frame.image)
        has_map = frame.competency_map is not None
        competency.set_data(frame.competency_map if has_map else blank)
        axes[1].set_title("competency map" if has_map else "competency map (not needed)")
        uv, visible = _paths_in_image(camera, frame)
        minimum = found.min_competency if found.min_competency is not None else np.ones(len(uv))
        kept = found.kept if found.kept is not None else np.zeros(len(uv), dtype=bool)
        shown = [
            i for i in range(len(uv)) if found.in_view[i] and np.count_nonzero(visible[i]) >= 2
        ]
        sampled.set_segments([uv[i][visible[i]] for i in shown])
        sampled.set_color([colour_map(float(minimum[i])) for i in shown])
        kept_paths.set_segments([uv[i][visible[i]] for i in shown if kept[i]])
        chosen = found.chosen
        line = uv[chosen][visible[chosen]] if chosen is not None else np.zeros((0, 2))
        chosen_path.set_data(line[:, 0], line[:, 1])
        verdict = "SAFE RESPONSE" if frame.plan.safe_response else f"kept {int(kept.sum())}"
        axes[3].set_title(f"kept paths — {verdict}")
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, images, duration=1.0 / fps, loop=0)
    return path
