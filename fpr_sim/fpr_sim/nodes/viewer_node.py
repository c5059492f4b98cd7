"""The viewer node: the stack's robot live in the browser (MeshCat), drawn from the ground truth at a display rate.

`fpr-launch --view` starts it. It reads the telemetry only, never the 1 kHz critical path: the
ground truth /fpr/state_truth (100 Hz by default) and the reference's platform path
/fpr/path/desired; a timer draws the newest state at `rate_hz` and the path the platform flew
(at most `fpr_sim.view.viewer.PATH_POINTS` points, decimated). Its URL (127.0.0.1) is logged at start.
The bodies are placed by the plant's Pinocchio model: the shared parameters with the keys of
`plant_params_file`, as the simulator's. Thrust vectors are not drawn (they are on the critical path).
The scene is drawn as the simulator publishes it (the latched /fpr/scene_markers: the true world's scene,
moved by its plant override), and the true contact force (/fpr/contact_wrench_truth, in the tool frame) as an
arrow from the tool frame's origin. A message the viewer cannot draw (a malformed scene, a wrench in another
frame or not finite) is refused with a warning naming what is wrong (`rejected`), and what was drawn stays.
"""
from __future__ import annotations

import sys

import numpy as np
from fpr_msgs.msg import RobotState
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from fpr_control.common.parameters import ParameterError, load_plant_overrides, plant_parameters
from fpr_control.interface.ros_interface import (
    CONTACT_WRENCH_TOPIC,
    LATCHED_QOS,
    SCENE_MARKERS_TOPIC,
    TELEMETRY_QOS,
    TRUTH_TOPIC,
    declare,
    declare_robot_parameters,
    finite_vector,
    refuse_unknown_parameters,
    run_node,
)
from fpr_control.interface.scene_messages import DESIRED_PATH_TOPIC
from fpr_control.interface.wrench_messages import TOOL_FRAME, tool_rotation, wrench_vector
from fpr_control.maths.rotations import bryant_rotation

from fpr_sim.nodes.scene_markers import shapes_from_markers
from fpr_sim.view.viewer import PATH_POINTS, RobotView


class ViewerNode(Node):
    def __init__(self, visualizer=None, **node_options) -> None:
        super().__init__("viewer", **node_options)
        params = declare_robot_parameters(self)
        rate_hz = declare(self, "rate_hz", 25.0, "frames drawn per second", 0.1, 100.0)
        plant_file = declare(self, "plant_params_file", "", "the simulator's plant override, for the drawn "
                             "geometry (empty: the shared parameters)")
        refuse_unknown_parameters(self)
        params = plant_parameters(params, load_plant_overrides(plant_file) if plant_file else None)
        self.view = RobotView(params, visualizer, thrusts=False)
        self.params = params
        self.contact_force: np.ndarray | None = None   # the newest contact force, tool frame
        self.rejected = {"scene": 0, "contact wrench": 0}
        self.latest: np.ndarray | None = None
        self.drawn_step = -1
        self.latest_step = -1
        self.actual: list[np.ndarray] = []
        self.create_subscription(RobotState, TRUTH_TOPIC, self.on_truth, TELEMETRY_QOS)
        self.create_subscription(Path, DESIRED_PATH_TOPIC, self.on_desired_path, 10)
        self.create_subscription(MarkerArray, SCENE_MARKERS_TOPIC, self.on_scene, LATCHED_QOS)
        self.create_subscription(WrenchStamped, CONTACT_WRENCH_TOPIC, self.on_contact_wrench, TELEMETRY_QOS)
        self.create_timer(1.0 / rate_hz, self.draw)
        self.get_logger().info(f"viewer: {self.view.url}")

    def on_truth(self, message: RobotState) -> None:
        try:
            q = finite_vector(message.q, 18, "q")
        except ValueError as error:
            self.get_logger().warning(f"rejected ground truth: {error}", throttle_duration_sec=1.0)
            return
        if message.step < self.latest_step:   # a restarted simulator: a new path
            self.actual.clear()
        self.latest, self.latest_step = q, message.step
        self.actual.append(q[:3].copy())
        if len(self.actual) > 4 * PATH_POINTS:
            del self.actual[::2]   # thin the old points evenly: the drawn path stays bounded

    def on_desired_path(self, message: Path) -> None:
        points = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in message.poses])
        if len(points) >= 2 and np.all(np.isfinite(points)):
            self.view.show_paths(desired=points)

    def reject(self, what: str, error: Exception) -> None:
        self.rejected[what] += 1
        self.get_logger().warning(f"rejected {what}: {error}", throttle_duration_sec=1.0)

    def on_scene(self, message: MarkerArray) -> None:
        try:
            shapes = shapes_from_markers(message)
        except ValueError as error:
            self.reject("scene", error)
            return
        self.view.show_scene(shapes)

    def on_contact_wrench(self, message: WrenchStamped) -> None:
        try:
            if message.header.frame_id != TOOL_FRAME:
                raise ValueError(f"frame '{message.header.frame_id}', expected '{TOOL_FRAME}'")
            self.contact_force = wrench_vector(message)[:3]
        except ValueError as error:
            self.reject("contact wrench", error)

    def draw(self) -> None:
        if self.latest is None or self.latest_step == self.drawn_step:
            return
        self.drawn_step = self.latest_step
        self.view.show(self.latest)
        self.view.show_paths(actual=np.array(self.actual))
        if self.contact_force is not None:
            platform = bryant_rotation(self.latest[3:6])
            origin = self.latest[:3] + platform @ np.asarray(self.params.tool_tip_position)
            force = tool_rotation(platform, self.params.tool_tip_orientation) @ self.contact_force
            self.view.show_contact_force(origin, force)


def main(args=None) -> int:
    return run_node(ViewerNode, (ParameterError, FileNotFoundError), args)


if __name__ == "__main__":
    sys.exit(main())
