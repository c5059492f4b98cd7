"""The command-line options fpr-launch and fpr-demo share: the stack's noise, drag, clock and layout, and PX4."""
from __future__ import annotations

import argparse
from pathlib import Path

from fpr_control.common import cli_types

from .stack import DEFAULT_LAYOUT, LAYOUTS


def add_stack_arguments(parser: argparse.ArgumentParser) -> None:
    """The options fpr-launch and fpr-demo share, defined once: noise, drag, clock, log level, layout."""
    parser.add_argument("--free-running", action="store_true",
                        help="simulator on a wall timer instead of lockstep: the plant steps at the control rate "
                             "whether the controllers kept up or not (each drone's newest command held), as a real "
                             "robot would")
    parser.add_argument("--no-noise", action="store_true", help="perfect measurements")
    parser.add_argument("--no-drag", action="store_true", help="no drag on the drones")
    parser.add_argument("--use-sim-time", action="store_true", help="controllers and recorder follow /clock")
    parser.add_argument("--log-level", default="", help="ROS log level of every node (e.g. warn)")
    parser.add_argument("--layout", choices=LAYOUTS, default=DEFAULT_LAYOUT,
                        help=f"which nodes share a process (default {DEFAULT_LAYOUT}): separate = one process per "
                             "node; composed = the passive and the three attitude controllers in one process, the "
                             "simulator in another; single = simulator and controllers in one process (the "
                             "fastest; simulator backend only)")


def add_scene_argument(parser: argparse.ArgumentParser) -> None:
    """--scene, which fpr-launch and fpr-demo share: the true world's scene, given to the simulator only."""
    parser.add_argument("--scene", default="", metavar="FILE",
                        help="what the tool (tool.* of the parameters) touches, the true world's: a scene YAML file "
                             "or the name of a shipped one (empty, wall, hole; fpr_sim/config/scenes/); the "
                             "simulator only (default: nothing; docs/interaction.md)")


def add_px4_arguments(parser: argparse.ArgumentParser, launcher: bool = True) -> None:
    """--px4 and its options: fpr-launch's (launcher), or fpr-demo's (which always arms, and keeps the
    instances' folders in its output folder)."""
    group = parser.add_argument_group("PX4 in the loop (docs/px4.md, step 8)")
    group.add_argument("--px4", action="store_true",
                       help="three PX4 SITL autopilots fly the drones: px4_simulator instead of the simulator, and "
                            "the MAVLink bridge; without --px4-bin the three PX4 instances are started by you")
    if launcher:
        group.add_argument("--vehicles", action="store_true",
                           help="fly PX4 vehicles (docs/px4.md): the MAVLink bridge (--bridge-params) and the state "
                                "estimator instead of a simulator; the passive controller waits for a RunMission "
                                "goal unless --mission is given")
        group.add_argument("--px4-arm", action="store_true",
                           help="with --px4: once the PX4s accept them, switch all three to OFFBOARD and arm them "
                                "(through /fpr/vehicle_command; the plant is held until all three are armed)")
    group.add_argument("--px4-bin", type=cli_types.existing_file, default=None, metavar="PATH",
                       help="with --px4: start three instances of this PX4 SITL binary "
                            "(PX4-Autopilot/build/px4_sitl_default/bin/px4)")
    group.add_argument("--px4-sitl-file", type=cli_types.existing_file, default=None, metavar="FILE",
                       help="with --px4: rotor, sensor and link parameters (default fpr_sim/config/px4_sitl.yaml; "
                            "its link.base_port - 4560 is the first PX4 instance)")
    group.add_argument("--px4-run-dir", type=Path, default=None, metavar="DIR",
                       help="with --px4-bin: the instances' working folders go here, px4-<instance> (default: "
                            + ("a folder under the system's temporary folder)" if launcher else "<out>/px4)"))
    group.add_argument("--bridge-params", type=cli_types.existing_file, default=None, metavar="FILE",
                       help="with --px4: the MAVLink bridge's parameter file (default fpr_bringup/config/"
                            "mavlink_bridge.yaml; the vehicles' ports, system ids and thrust model are set from the "
                            "PX4 SITL file)")


def px4_options(args: argparse.Namespace) -> dict:
    """The StackOptions fields of the --px4 arguments; ValueError for a PX4 option without --px4."""
    given = [name for name in ("px4_bin", "px4_sitl_file", "px4_run_dir", "bridge_params")
             if getattr(args, name) is not None] + (["px4_arm"] if getattr(args, "px4_arm", False) else [])
    if getattr(args, "vehicles", False):
        if args.px4 or given != (["bridge_params"] if args.bridge_params is not None else []):
            raise ValueError("--vehicles flies vehicles: of the PX4 options it takes --bridge-params only")
        return {"backend": "px4", "bridge_params": str(args.bridge_params or "")}
    if given and not args.px4:
        raise ValueError(f"--{given[0].replace('_', '-')} needs --px4")
    if args.px4_run_dir is not None and args.px4_bin is None:
        raise ValueError("--px4-run-dir needs --px4-bin (the folders are those of the instances it starts)")
    if not args.px4:
        return {}
    return {"backend": "px4_sitl", "px4_bin": str(args.px4_bin or ""), "px4_sitl_file": str(args.px4_sitl_file or ""),
            "px4_run_dir": str(args.px4_run_dir or ""), "bridge_params": str(args.bridge_params or "")}
