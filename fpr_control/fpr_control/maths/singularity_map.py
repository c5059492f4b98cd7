"""`fpr-singularity-map`: the singularity locus of Fig. 4 (|det A| small over (q2, q3) for four values of q1).

Cells where |det A| falls below the threshold, or where the signed det A changes sign between
neighbouring cells (a zero crossing the grid would otherwise step over), are drawn as singular.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fpr_control.common import cli_types
from fpr_control.maths.kinematics import singularity_matrix
from fpr_control.common.parameters import ParameterError, RobotParameters

FIGURE_Q1 = (0.0, -np.pi / 6, -np.pi / 3, -np.pi / 2)
FIGURE_THRESHOLD = 5e-4  # the paper's "close to zero" for Fig. 4


def signed_det_grid(q1: float, resolution: int, params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """Signed det A over (q2, q3) in [-pi/2, pi/2]^2; returns (axis values, grid indexed [q3, q2])."""
    axis = np.linspace(-np.pi / 2, np.pi / 2, resolution)
    q2, q3 = np.meshgrid(axis, axis)
    angles = np.stack([np.full_like(q2, q1), q2, q3], axis=-1)
    return axis, np.linalg.det(singularity_matrix(angles, params))


def singular_cells(signed: np.ndarray, threshold: float) -> np.ndarray:
    """Boolean mask: |det A| < threshold, or a sign change to the next cell in either direction."""
    mask = np.abs(signed) < threshold
    sign = np.sign(signed)
    mask[:, :-1] |= sign[:, :-1] != sign[:, 1:]
    mask[:-1, :] |= sign[:-1, :] != sign[1:, :]
    return mask


def check_nominal_workspace(params: RobotParameters, points_per_axis: int = 60) -> dict:
    """Sample the open box (-pi/2, 0)^3: singularity-free iff det A keeps one sign and never reaches zero there."""
    axis = np.linspace(-np.pi / 2, 0.0, points_per_axis + 2)[1:-1]
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    signed = np.linalg.det(singularity_matrix(grid, params))
    magnitude = np.abs(signed)
    worst = np.unravel_index(np.argmin(magnitude), magnitude.shape)
    return {"singularity_free": bool(np.all(signed > 0) or np.all(signed < 0)),
            "min_abs_det": float(magnitude[worst]), "argmin": grid[worst].tolist(),
            "points": int(magnitude.size)}


def plot(results: list[tuple[float, np.ndarray, np.ndarray]], threshold: float, output: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    figure, axes = plt.subplots(2, 2, figsize=(9, 9), sharex=True, sharey=True)
    for ax, (q1, axis, mask) in zip(axes.ravel(), results):
        extent = (axis[0], axis[-1], axis[0], axis[-1])
        ax.imshow(mask, origin="lower", extent=extent, cmap="Greys", interpolation="nearest")
        ax.add_patch(Rectangle((-np.pi / 2, -np.pi / 2), np.pi / 2, np.pi / 2, fill=False, edgecolor="red",
                               linewidth=2, label="singularity-free workspace"))
        ax.set_title(f"q1 = {q1 / np.pi:+.3f} pi rad")
        ax.set_xlabel("q2 (rad)")
        ax.set_ylabel("q3 (rad)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    figure.suptitle(f"Singularity locus, |det A| < {threshold:g} (black)")
    figure.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fpr-singularity-map", description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=200, help="grid points per axis and panel (default 200)")
    # --out as on every fpr CLI; --output, its former name, still works.
    parser.add_argument("--out", "--output", dest="out", type=cli_types.writable_file,
                        default=Path("results/singularity_map.png"), help="PNG path")
    parser.add_argument("--threshold", type=cli_types.positive_float, default=FIGURE_THRESHOLD,
                        help=f"|det A| below which a cell is singular (default {FIGURE_THRESHOLD:g}, as Fig. 4)")
    parser.add_argument("--params", type=cli_types.existing_file, default=None,
                        help="ROS 2 parameter file (default: paper values)")
    args = parser.parse_args(argv)
    if args.resolution < 2 or args.resolution > 4000:
        parser.error("--resolution must be in [2, 4000]")
    try:
        params = RobotParameters.from_yaml(args.params) if args.params else RobotParameters()
    except ParameterError as error:
        parser.error(str(error))
    threshold = args.threshold

    start = time.perf_counter()
    results = []
    for q1 in FIGURE_Q1:
        axis, signed = signed_det_grid(q1, args.resolution, params)
        results.append((q1, axis, singular_cells(signed, threshold)))
    compute_s = time.perf_counter() - start
    plot(results, threshold, args.out)
    workspace = check_nominal_workspace(params)
    print(f"computed 4 x {args.resolution}x{args.resolution} cells in {compute_s:.3f} s; wrote {args.out}")
    for q1, _, mask in results:
        print(f"  q1 = {q1:+.4f} rad: {mask.mean() * 100:5.2f} % of cells singular")
    verdict = "is singularity-free" if workspace["singularity_free"] else "CONTAINS a singularity"
    print(f"open box (-pi/2, 0)^3 {verdict}: det A keeps one sign on {workspace['points']} points, "
          f"min |det A| = {workspace['min_abs_det']:.3e} at q = {np.round(workspace['argmin'], 3).tolist()}")
    return 0 if workspace["singularity_free"] else 1


if __name__ == "__main__":
    sys.exit(main())
