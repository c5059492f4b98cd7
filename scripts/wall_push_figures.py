"""The wall_push task in one process: the table of docs/interaction.md and its three figures.

    source scripts/env.sh && python scripts/wall_push_figures.py [--seed N] [--out results/wall_push] [--no-plots]

Noise 1e-2 and the drag on, the drag unknown to the controller (the shared parameters with the probe of
tool_probe.yaml); the true wall is fpr_sim's scene `wall_push` (moved by --offset, unknown to the
controller). Printed: the normal-force RMSE while holding and while sliding, whether the contact was
ever lost in them, the tool's position error along the wall, the sensorless estimate against the true
contact wrench, the run's contact events.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.contact_mission import load_contact_mission
from fpr_control.controllers.contact_monitor import contact_events
from fpr_control.maths.rotations import bryant_rotation
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.scene import load_scene

HOLD, SLIDE = 3, 4   # the mission's segments (0-based)
SETPOINT_N = 5.0


def tool_positions(passive: np.ndarray, tip) -> np.ndarray:
    """The tool frame's origin (N, 3) along passive coordinates (N, >= 6)."""
    return passive[:, :3] + np.einsum("nij,j->ni", bryant_rotation(passive[:, 3:6]), np.asarray(tip))


def measure(seed: int = 0, offset=(0.0, 0.0, 0.0), params: RobotParameters | None = None) -> dict:
    """Run wall_push and return its figures (and the arrays the plots draw)."""
    params = params or RobotParameters.from_yaml(config_path("params.yaml"), config_path("tool_probe.yaml"))
    mission, schedule = load_contact_mission(config_path("mission_wall_push.yaml"))
    overrides = {"scene.offset": list(offset)} if any(offset) else None
    loop = ClosedLoop(params, mission, seed=seed, scene=load_scene("wall_push"), plant_overrides=overrides,
                      contact=schedule)
    record, rtf = loop.run()
    ends = mission.tables.ends
    direction = schedule.phases[HOLD].direction
    push = -record.contact_wrench[:, :3] @ direction
    tool = tool_positions(record.coordinates, params.tool_tip_position)
    wanted = tool_positions(record.reference, params.tool_tip_position)
    windows = {name: (record.time >= ends[k] + 0.0) & (record.time < ends[k + 1])
               for name, k in (("hold", HOLD), ("slide", SLIDE))}
    contact = windows["hold"] | windows["slide"]
    along = np.abs(tool[:, 1:3] - wanted[:, 1:3])[contact]
    estimate_error = record.contact_estimate[:, :3] - record.contact_wrench[:, :3]
    figures = {
        "seed": seed, "offset": list(offset), "real_time_factor": rtf,
        "hold_force_rmse": float(np.sqrt(np.mean((push[windows["hold"]] - SETPOINT_N) ** 2))),
        "slide_force_rmse": float(np.sqrt(np.mean((push[windows["slide"]] - SETPOINT_N) ** 2))),
        "contact_lost_steps": int(np.count_nonzero(push[contact] <= 0.0)),
        "min_push_in_contact": float(push[contact].min()),
        "max_push": float(push.max()),
        "along_wall_error_max": float(along.max()),
        "along_wall_error_max_y_z": along.max(axis=0).tolist(),
        "estimate_rmse": float(np.sqrt(np.mean(np.sum(estimate_error[contact] ** 2, axis=1)))),
        "estimate_normal_rmse": float(np.sqrt(np.mean((estimate_error[contact] @ direction) ** 2))),
        "events": contact_events(params, ends, schedule.table(), record.time, record.contact_estimate),
    }
    return figures | {"arrays": (record, push, tool, wanted, ends, loop.plant.scene)}


def plot(figures: dict, out: Path) -> list[Path]:
    import matplotlib   # noqa: PLC0415 (only with plots)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt   # noqa: PLC0415
    record, push, tool, wanted, ends, scene = figures["arrays"]
    setpoint = np.zeros_like(record.time)
    for k in (2, 3, 4, 5):
        inside = (record.time >= ends[k]) & (record.time < ends[k + 1])
        setpoint[inside] = {2: np.nan, 3: SETPOINT_N, 4: SETPOINT_N, 5: np.nan}[k]
    paths = []
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(record.time, push, lw=0.6, label="true normal force")
    ax.plot(record.time, -record.contact_estimate[:, 0], lw=0.6, alpha=0.7, label="sensorless estimate")
    ax.plot(record.time, setpoint, "k--", lw=1.0, label="setpoint (hold, slide)")
    ax.set(xlabel="t (s)", ylabel="push on the wall (N)", title="wall_push: normal force")
    ax.legend(loc="upper right", fontsize=8)
    paths.append(out / "wall_push_force.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 5))
    wall_x = scene.planes[0].point[0]
    ax.axvline(wall_x, color="grey", lw=4, alpha=0.5, label="true wall")
    ax.axvline(0.40, color="k", ls=":", lw=1, label="believed wall")
    ax.plot(wanted[:, 0], wanted[:, 1], "k--", lw=1, label="tool centre, reference")
    ax.plot(tool[:, 0], tool[:, 1], lw=0.8, label="tool centre, true")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="wall_push: tool path, seen from above")
    ax.legend(loc="lower left", fontsize=8)
    paths.append(out / "wall_push_path.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for axis, name, ax in zip(range(3), "xyz", axes):
        ax.plot(record.time, record.contact_wrench[:, axis], lw=0.6, label="true")
        ax.plot(record.time, record.contact_estimate[:, axis], lw=0.6, alpha=0.7, label="estimate")
        ax.set_ylabel(f"F_{name} (N)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("wall_push: contact force on the tool, sensorless estimate against truth")
    axes[-1].set_xlabel("t (s)")
    paths.append(out / "wall_push_estimate.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--offset", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                        help="move the true wall (scene.offset, m), unknown to the controller")
    parser.add_argument("--out", type=Path, default=Path("results/wall_push"))
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args()
    figures = measure(args.seed, tuple(args.offset))
    printed = {key: value for key, value in figures.items() if key != "arrays"}
    print(json.dumps(printed, indent=2))
    if not args.no_plots:
        args.out.mkdir(parents=True, exist_ok=True)
        print("wrote", ", ".join(str(path) for path in plot(figures, args.out)))


if __name__ == "__main__":
    main()
