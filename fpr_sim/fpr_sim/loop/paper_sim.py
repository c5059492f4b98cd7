"""`fpr-paper-sim`: the paper's section V scenario in one process, with summary.json, Figs. 6-8 and Table II."""
from __future__ import annotations

import argparse
import sys

from pathlib import Path

from fpr_control.common import cli_types
from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import ParameterError, RobotParameters, load_plant_overrides
from fpr_control.controllers.contact_mission import load_contact_mission
from fpr_control.controllers.contact_monitor import contact_events
from fpr_control.maths.trajectory import MissionError

from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.scene import load_scene


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-paper-sim", description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=cli_types.duration_s, default=None,
                        help="simulated seconds (default: the whole mission)")
    parser.add_argument("--seed", type=cli_types.seed, default=0, help="measurement-noise seed (default 0)")
    parser.add_argument("--no-noise", action="store_true", help="perfect measurements")
    parser.add_argument("--no-drag", action="store_true", help="no aerodynamic drag on the drones")
    parser.add_argument("--mission", type=cli_types.existing_file, default=None,
                        help="mission YAML (default: fpr_control/config/mission_paper.yaml); its segments' contact "
                             "phases (e.g. mission_wall_push.yaml, docs/interaction.md) are flown and checked")
    parser.add_argument("--params", type=cli_types.existing_file, action="append", default=None, metavar="FILE",
                        help="ROS 2 parameter file (default: fpr_control/config/params.yaml); repeated, each later "
                             "file replaces the keys it holds, e.g. --params params.yaml --params "
                             "paper_controller.yaml for the paper's controller, or --params params.yaml --params "
                             "drones_6.yaml for six drones (the mission's three legs repeated, docs/n_drones.md)")
    parser.add_argument("--plant-params", type=cli_types.existing_file, default=None, metavar="FILE",
                        help="partial parameter file: the true world (masses, inertias, geometry, joint offset, "
                             "drag, noise) where it differs from the controllers' model")
    parser.add_argument("--scene", default=None, metavar="FILE",
                        help="what the tool (tool.* of the parameters) touches: a scene YAML file or the name of a "
                             "shipped one (empty, wall, hole; fpr_sim/config/scenes/); default: nothing")
    parser.add_argument("--out", type=cli_types.writable_folder, default=Path("results/paper_sim"),
                        help="output folder")
    parser.add_argument("--no-plots", action="store_true", help="write summary.json only")
    parser.add_argument("--view", action="store_true",
                        help="show the run live in a 3-D view in the browser (MeshCat on 127.0.0.1, its URL is "
                             "printed), then replay it there at real time")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        params = RobotParameters.from_yaml(*(args.params or [config_path("params.yaml")]))
        mission, contact = load_contact_mission(args.mission or config_path("mission_paper.yaml"))
        # A mission file names three legs; with geometry.drone_count N, leg i follows leg ((i - 1) mod 3) + 1.
        mission = mission.for_drones(params.drone_count)
        overrides = load_plant_overrides(args.plant_params) if args.plant_params else None
        scene = load_scene(args.scene) if args.scene else None
        loop = ClosedLoop(params, mission, seed=args.seed, noise=not args.no_noise, drag=not args.no_drag,
                          plant_overrides=overrides, scene=scene, contact=contact if contact.has_contact else None)
        args.out.mkdir(parents=True, exist_ok=True)
    except (ParameterError, MissionError, OSError) as error:
        print(f"fpr-paper-sim: {error}", file=sys.stderr)
        return 2

    view = None
    if args.view:
        from fpr_sim.view.viewer import LiveRunView  # noqa: PLC0415 (meshcat only with --view)
        view = LiveRunView(loop)
        print(f"viewer: {view.url}")

    def progress(fraction: float) -> None:
        print(f"\r  simulated {fraction * 100:5.1f} %", end="", flush=True)
        if view is not None:
            view.progress(fraction)

    record, real_time_factor = loop.run(args.duration, progress=progress)
    print()
    summary = report.summarise(record, args.seed, real_time_factor, params, overrides)
    if scene is not None:
        summary["scene"] = report.contact_summary(record, loop.plant.scene.source)
    if contact.has_contact:   # what the controller felt of its contacts (fpr_control.controllers.contact_monitor)
        summary["contact_events"] = contact_events(params, mission.tables.ends, contact.table(), record.time,
                                                   record.contact_estimate)
    if loop.params.drag_identification_memory > 0.0:   # what the controller learnt (fpr_control.controllers)
        summary["drag_identification"] = {"estimate": loop.passive.setpoints.drag_estimate.tolist(),
                                          "projected": loop.passive.setpoints.drag_at_bound.tolist()}
    path = report.write_summary(summary, args.out)
    plots = [] if args.no_plots else report.plot(record, args.out)
    print(report.table(summary))
    print(f"wrote {path}" + "".join(f", {p.name}" for p in plots))
    if view is not None:
        print(f"replaying the run at real time in {view.url} (Ctrl-C stops)")
        with view:
            try:
                view.replay(record)
            except KeyboardInterrupt:
                pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
