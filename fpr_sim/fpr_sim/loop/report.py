"""Run records, error summary (summary.json), the paper's Table II beside ours, and the plots of Figs. 6-8.

Shared by the in-process runner (`fpr-paper-sim`) and the ROS demo, so both report alike.
Errors are taken from ground truth: passive coordinates against the mission reference q_p^d(t),
drone angles against the attitude setpoint eta_i^d the controllers asked for at that step.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpr_sim.plant.plant import COORDINATE_NAMES as COORDINATE_NAMES, coordinate_names  # re-exported

# Table II: mean of the absolute value of the filtered error (m or rad).
PAPER_TABLE_II = {"x": 3.8e-3, "y": 7.2e-4, "z": 2.7e-3, "phi_p": 5.0e-3, "theta_p": 4.4e-3, "psi_p": 1.7e-3,
                  "q1": 7.3e-3, "q2": 5.6e-3, "q3": 6.5e-3,
                  "phi1": 1.4e-3, "theta1": 1.3e-3, "psi1": 4.7e-4, "phi2": 7.8e-4, "theta2": 7.3e-4,
                  "psi2": 4.5e-4, "phi3": 4.2e-4, "theta3": 5.2e-4, "psi3": 4.5e-4}
# The paper's conclusion, our acceptance bounds: passive < 7.5e-3, drone angles < 1.5e-3.
PASSIVE_BOUND, ATTITUDE_BOUND = 7.5e-3, 1.5e-3


@dataclass
class RunRecord:
    """Everything a run logs, one row per control step."""

    time: np.ndarray  # (N,)
    coordinates: np.ndarray  # (steps, 18) ground truth (6 + 4 D for D drones: the shapes below are for 3)
    reference: np.ndarray  # (steps, 9) q_p^d
    attitude_setpoint: np.ndarray  # (steps, 9) eta_i^d, drones 1..3
    thrust: np.ndarray  # (steps, 3) u1
    torque: np.ndarray  # (steps, 3, 3) tau_i
    # (N, 3) the passive controller's flag per drone: its thrust demand was saturated (thrust_mapping). Only the
    # in-process loop records it; a record rebuilt from the ROS logs (fpr-demo) holds False.
    saturated: np.ndarray
    # (N, 6) ground truth: the tool-scene contact wrench of the step that followed the row's sample (force, then
    # torque about the tool frame's origin, world frame; `Plant.contact_wrench`); zeros without contact.
    contact_wrench: np.ndarray
    # (N, 6) the passive controller's sensorless estimate of that wrench at the step (`contact_wrench_estimate`);
    # zeros when it does not run (no tool and no contact phase). Only the in-process loop records it.
    contact_estimate: np.ndarray

    @classmethod
    def allocate(cls, steps: int, drones: int = 3) -> "RunRecord":
        n = drones
        return cls(np.zeros(steps), np.zeros((steps, 6 + 4 * n)), np.zeros((steps, 6 + n)), np.zeros((steps, 3 * n)),
                   np.zeros((steps, n)), np.zeros((steps, n, 3)), np.zeros((steps, n), dtype=bool),
                   np.zeros((steps, 6)), np.zeros((steps, 6)))

    @property
    def drones(self) -> int:
        return self.thrust.shape[1]

    def errors(self) -> np.ndarray:
        """(steps, 6 + 4N) signed errors: passive coordinates minus reference, drone angles minus setpoint
        (wrapped)."""
        errors = np.empty_like(self.coordinates)
        size = self.reference.shape[1]
        errors[:, :size] = self.coordinates[:, :size] - self.reference
        errors[:, size:] = np.remainder(self.coordinates[:, size:] - self.attitude_setpoint + np.pi,
                                        2 * np.pi) - np.pi
        return errors


def summarise(record: RunRecord, seed: int, real_time_factor: float, params=None, plant_overrides=None) -> dict:
    """Mean and max |error| per coordinate; with `params` (the controllers' RobotParameters) also both parameter
    sets: `controller_parameters` and `plant_parameters` (the same, with `plant_overrides` replaced)."""
    errors = np.abs(record.errors())
    names = coordinate_names(record.drones)
    summary = {"mean_abs_error": dict(zip(names, errors.mean(axis=0).tolist())),
            "max_abs_error": dict(zip(names, errors.max(axis=0).tolist())),
            "duration_s": float(record.time[-1] - record.time[0] + (record.time[1] - record.time[0])
                                if len(record.time) > 1 else 0.0),
            "seed": int(seed), "real_time_factor": float(real_time_factor)}
    if params is not None:
        from fpr_control.common.parameters import plant_parameters
        summary["controller_parameters"] = params.to_flat()
        summary["plant_overrides"] = dict(plant_overrides or {})
        summary["plant_parameters"] = plant_parameters(params, plant_overrides).to_flat()
    return summary


def contact_summary(record: RunRecord, source: str) -> dict:
    """summary.json's `scene` block: the scene run (its source) and, from the record's true contact wrench, the
    largest contact force (N) and the number of steps in contact (a force that is not zero)."""
    force = record.contact_wrench[:, :3]
    return {"source": source,
            "max_contact_force": float(np.linalg.norm(force, axis=1).max()) if len(force) else 0.0,
            "contact_steps": int(np.count_nonzero(force.any(axis=1)))}


def estimate_error(truth: np.ndarray, estimate: np.ndarray) -> dict:
    """The sensorless contact wrench estimate against the true contact wrench, row by row ((n, 6) each, the same
    axes), over the rows in contact (a true force that is not zero): the force error's RMSE (N; None without such a
    row) and the number of rows compared."""
    truth, estimate = np.asarray(truth, dtype=float).reshape(-1, 6), np.asarray(estimate, dtype=float).reshape(-1, 6)
    contact = truth[:, :3].any(axis=1)
    error = estimate[contact, :3] - truth[contact, :3]
    return {"estimate_force_rmse": float(np.sqrt(np.mean(np.sum(error ** 2, axis=1)))) if len(error) else None,
            "estimate_compared_steps": int(len(error))}


def within_paper_bounds(summary: dict) -> bool:
    means = summary["mean_abs_error"]
    passive = 6 + (len(means) - 6) // 4   # 6 + N of the 6 + 4N coordinates
    return all(means[name] < (PASSIVE_BOUND if index < passive else ATTITUDE_BOUND)
               for index, name in enumerate(means))


def table(summary: dict) -> str:
    """Our mean and max errors beside the paper's Table II."""
    lines = [f"{'coordinate':<10} {'mean |e|':>10} {'max |e|':>10} {'Table II':>10} {'ratio':>7}"]
    for name in summary["mean_abs_error"]:
        mean, peak = summary["mean_abs_error"][name], summary["max_abs_error"][name]
        paper = PAPER_TABLE_II.get(name)   # the paper has three drones
        lines.append(f"{name:<10} {mean:10.2e} {peak:10.2e} " + (f"{paper:10.1e} {mean / paper:7.2f}" if paper
                                                                  else f"{'-':>10} {'-':>7}"))
    verdict = "within" if within_paper_bounds(summary) else "OUTSIDE"
    lines.append(
        f"mean errors {verdict} the paper's bounds (passive < {PASSIVE_BOUND:g}, drones < {ATTITUDE_BOUND:g}); "
        f"real-time factor {summary['real_time_factor']:.2f}"
    )
    return "\n".join(lines)


def write_summary(summary: dict, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2) + "\n")
    return path


SYMBOLS = ("$x$", "$y$", "$z$", r"$\phi_p$", r"$\theta_p$", r"$\psi_p$", "$q_1$", "$q_2$", "$q_3$",
           *(rf"$\{angle}_{i}$" for i in (1, 2, 3) for angle in ("phi", "theta", "psi")))
UNITS = ("m",) * 3 + ("rad",) * 15
TORQUE_FILTER_S = 0.05   # Fig. 8: width of the moving average drawn over the raw torques


def moving_average(signal: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average of `signal` over `width` samples (shorter at the ends, never padded with zeros)."""
    if width < 1:
        raise ValueError(f"width must be at least 1 sample, got {width}")
    kernel = np.ones(width)
    return np.convolve(signal, kernel, mode="same") / np.convolve(np.ones_like(signal), kernel, mode="same")


PLOT_VERTICES = 4000  # at most this many vertices per drawn line (a 44 s run at 1 kHz has 44000 samples)


def envelope(t: np.ndarray, y: np.ndarray, vertices: int = PLOT_VERTICES) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) thinned to about `vertices` samples that draw the same line at print resolution: of each of
    vertices / 2 consecutive runs of samples the smallest and the largest (a spike stays), plus both ends, in
    time order. Drawing and writing the PDFs of 44000-sample lines took most of a demo's reporting time."""
    n = len(y)
    if n <= vertices:
        return t, y
    run = -(-n // (vertices // 2))  # samples per run, rounded up
    padded = np.concatenate((y, np.full(-n % run, y[-1])))  # the last run padded with the last sample
    runs = padded.reshape(-1, run)
    starts = np.arange(runs.shape[0]) * run
    chosen = np.concatenate(([0, n - 1], np.minimum(starts + runs.argmin(axis=1), n - 1),
                             np.minimum(starts + runs.argmax(axis=1), n - 1)))
    keep = np.unique(chosen)
    return t[keep], y[keep]


def plot(record: RunRecord, out_dir: Path) -> list[Path]:
    """Figs. 6 (passive coordinates), 7 (drone 1 attitude), 8 (drone 2 inputs) and the tracking errors of
    Table II, each as PNG and as PDF (vector, for a paper); returns the paths written. The figures are drawn
    two at a time in forked worker processes (matplotlib draws on one core; it was most of the reporting time).
    The figures are the paper's, for three drones: a run of another number writes none (docs/n_drones.md)."""
    if record.drones != 3:
        return []
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    out_dir.mkdir(parents=True, exist_ok=True)
    figures = (_passive_coordinates_figure, _drone_attitude_figure, _drone_inputs_figure, _tracking_errors_figure)
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1),
                             mp_context=multiprocessing.get_context("fork")) as pool:
        # the costliest (18 axes) first, so that the two workers finish together
        drawn = {figure: pool.submit(figure, record, out_dir) for figure in reversed(figures)}
        return [path for figure in figures for path in drawn[figure].result()]


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _passive_coordinates_figure(record: RunRecord, out_dir: Path) -> list[Path]:
    t = record.time
    figure, axes = _pyplot().subplots(3, 3, figsize=(13, 9), sharex=True)
    for index, ax in enumerate(axes.ravel()):
        ax.plot(*envelope(t, record.reference[:, index]), "k--", linewidth=1, label="desired")
        ax.plot(*envelope(t, record.coordinates[:, index]), linewidth=1, label="tracked")
        ax.set_title(f"{SYMBOLS[index]} ({UNITS[index]})")
    axes[0, 0].legend()
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    figure.suptitle("Fig. 6: passive-architecture coordinates, desired and tracked (ground truth)")
    return _save(figure, out_dir / "fig6_passive_coordinates.png")


def _drone_attitude_figure(record: RunRecord, out_dir: Path) -> list[Path]:
    t = record.time
    figure, axes = _pyplot().subplots(3, 1, figsize=(10, 8), sharex=True)
    for index, ax in enumerate(axes):
        ax.plot(*envelope(t, record.attitude_setpoint[:, index]), "k--", linewidth=1, label="desired")
        ax.plot(*envelope(t, record.coordinates[:, 9 + index]), linewidth=1, label="tracked")
        ax.set_ylabel(f"{SYMBOLS[9 + index]} (rad)")
    axes[0].legend()
    axes[-1].set_xlabel("time (s)")
    figure.suptitle("Fig. 7: drone 1 attitude, desired and tracked")
    return _save(figure, out_dir / "fig7_drone1_attitude.png")


def _drone_inputs_figure(record: RunRecord, out_dir: Path) -> list[Path]:
    t = record.time
    figure, axes = _pyplot().subplots(4, 1, figsize=(10, 9), sharex=True)
    axes[0].plot(*envelope(t, record.thrust[:, 1]), linewidth=1)
    axes[0].set_ylabel("$u_1$ (N)")
    width = max(1, int(round(TORQUE_FILTER_S / (t[1] - t[0])))) if len(t) > 1 else 1
    for index, ax in enumerate(axes[1:], start=2):
        raw = record.torque[:, 1, index - 2]
        ax.plot(*envelope(t, raw), linewidth=0.4, color="0.75", label="commanded")
        ax.plot(*envelope(t, moving_average(raw, width)), linewidth=1.2, color="C0",
                label=f"{TORQUE_FILTER_S * 1e3:g} ms moving average")
        ax.set_ylabel(f"$u_{index}$ (N m)")
    axes[1].legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    figure.suptitle("Fig. 8: drone 2 thrust and torque inputs")
    return _save(figure, out_dir / "fig8_drone2_inputs.png")


def _tracking_errors_figure(record: RunRecord, out_dir: Path) -> list[Path]:
    t = record.time
    errors = record.errors()
    figure, axes = _pyplot().subplots(6, 3, figsize=(13, 15), sharex=True)
    for index, ax in enumerate(axes.ravel()):
        ax.plot(*envelope(t, errors[:, index]), linewidth=0.6)
        ax.axhline(0.0, color="k", linewidth=0.5)
        ax.set_title(f"{SYMBOLS[index]} error ({UNITS[index]}), mean |e| {np.abs(errors[:, index]).mean():.2e}",
                     fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    figure.suptitle("Tracking errors (Table II: their mean |e|), ground truth minus desired")
    return _save(figure, out_dir / "tracking_errors.png")


def _save(figure, path: Path) -> list[Path]:
    """The figure as `path` (PNG) and beside it as PDF; closes it."""
    import matplotlib.pyplot as plt

    figure.tight_layout()
    figure.savefig(path, dpi=110)
    vector = path.with_suffix(".pdf")
    figure.savefig(vector)
    plt.close(figure)
    return [path, vector]
