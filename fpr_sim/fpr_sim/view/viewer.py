"""A live 3-D view of the robot in the browser: platform, legs, drones, thrust vectors, desired and actual paths.

Drawn with MeshCat (`meshcat` on PyPI, the viewer Pinocchio's own `pinocchio.visualize.MeshcatVisualizer`
drives), chosen over `viser` because:
- its server runs as a separate process fed over ZeroMQ, so a frame costs the simulation a few
  socket sends (no web server, no asyncio loop in the simulating process);
- it serves its own bundled three.js client on 127.0.0.1 (no network needed, nothing fetched);
- its page keeps the three.js scene in a global (`viewer.scene`), with objects named by their
  path, which a browser test can inspect (fpr_sim/test/test_viewer.py); viser's React client
  keeps its scene out of a test's reach.

The bodies' poses come from the plant's own Pinocchio model (`Plant.ground_truth` of the paper
coordinates), not from the controllers' model. A `RobotView` draws one frame per `show` call; the
callers decide the display rate (`LiveRunView` in `fpr-paper-sim --view`, the `viewer` node,
`fpr_sim.nodes.viewer_node`, in `fpr-launch --view`). Scene paths: /fpr/platform, /fpr/leg{i}, /fpr/drone{i},
/fpr/thrust{i}, /fpr/path/desired, /fpr/path/actual; the scene the tool touches (`show_scene`, the solids of
`fpr_sim.view.scene_shapes`) under /fpr/scene/<name> (plane1, block1, hole1, ...) and the contact force as an
arrow from the tool frame's origin, /fpr/contact_force (`show_contact_force`, CONTACT_SCALE_M_PER_N).
"""
from __future__ import annotations

import time

import numpy as np

from fpr_control.common.parameters import RobotParameters

from fpr_sim.plant.plant import Plant
from fpr_sim.view.scene_shapes import scene_shapes

THRUST_SCALE_M_PER_N = 0.02   # drawn length of a thrust vector per newton (hover, ~31 N: 0.6 m)
CONTACT_SCALE_M_PER_N = 0.05  # drawn length of the contact force per newton (5 N: 0.25 m)
_CONTACT_COLOUR = 0xff7f0e
PATH_POINTS = 2000            # at most this many points per drawn path (decimated evenly)
_PLATFORM_COLOUR, _LEG_COLOUR, _DRONE_COLOUR, _THRUST_COLOUR = 0x4a6fa5, 0x888888, 0x222222, 0xd62728
_DESIRED_COLOUR, _ACTUAL_COLOUR = 0x2ca02c, 0x1f77b4


def _align_y(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +y (the axis of MeshCat's cylinders) to the unit vector `direction`."""
    y = np.array([0.0, 1.0, 0.0])
    axis = np.cross(y, direction)
    s, c = np.linalg.norm(axis), float(y @ direction)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * skew + (1 - c) * skew @ skew


def segment_transform(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """4x4 placing a unit-height MeshCat cylinder (along y, centred) from `start` to `end`."""
    vector = np.asarray(end, float) - np.asarray(start, float)
    length = float(np.linalg.norm(vector))
    transform = np.eye(4)
    transform[:3, :3] = _align_y(vector / length if length > 1e-12 else np.array([0.0, 1.0, 0.0])) @ np.diag(
        [1.0, max(length, 1e-6), 1.0])
    transform[:3, 3] = (np.asarray(start, float) + np.asarray(end, float)) / 2
    return transform


def pose_transform(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation, position
    return transform


def decimated(points: np.ndarray, most: int = PATH_POINTS) -> np.ndarray:
    """At most `most` of `points` (n, 3), evenly spaced, keeping the last."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) <= most:
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, most).round().astype(int))]


class RobotView:
    """The robot in a MeshCat scene; `show` moves it. `url` is the page to open (127.0.0.1)."""

    def __init__(self, params: RobotParameters, visualizer=None, thrusts: bool = True) -> None:
        import meshcat  # noqa: PLC0415 (only the views need it)
        import meshcat.geometry as geometry  # noqa: PLC0415

        self.params = params
        self.plant = Plant(params)
        self.visualizer = visualizer if visualizer is not None else meshcat.Visualizer()
        self._geometry = geometry
        root = self.visualizer["fpr"]
        p = params
        phong = geometry.MeshLambertMaterial
        root["platform"].set_object(geometry.Cylinder(0.02, p.platform_radius * 1.2), phong(color=_PLATFORM_COLOUR))
        for i in (1, 2, 3):
            root[f"leg{i}"].set_object(geometry.Cylinder(1.0, 0.012), phong(color=_LEG_COLOUR))
            root[f"drone{i}"].set_object(geometry.Box([0.35, 0.35, 0.05]), phong(color=_DRONE_COLOUR))
            if thrusts:  # without them (the stack's viewer node: no 1 kHz thrust stream off the hot path)
                root[f"thrust{i}"].set_object(geometry.Cylinder(1.0, 0.01), phong(color=_THRUST_COLOUR))
        # the platform's cylinder lies along y: turn it to lie in the platform plane (axis along z_p)
        self._platform_shape = np.eye(4)
        self._platform_shape[:3, :3] = _align_y(np.array([0.0, 0.0, 1.0]))
        self._attachments = np.array([[p.platform_radius * np.cos(g), p.platform_radius * np.sin(g), 0.0]
                                      for g in p.attachment_angles])
        self._contact_drawn = False

    @property
    def url(self) -> str:
        return self.visualizer.url()

    def show(self, q: np.ndarray, thrust_world: np.ndarray | None = None) -> None:
        """Place every body at the paper coordinates q (18,); thrust_world (3, 3): one world vector per drone [N]."""
        truth = self.plant.ground_truth(self.plant.to_internal(np.asarray(q, dtype=float)))
        root = self.visualizer["fpr"]
        root["platform"].set_transform(pose_transform(truth.platform_rotation, truth.platform_position)
                                       @ self._platform_shape)
        attachments = truth.platform_position + self._attachments @ truth.platform_rotation.T
        for i in range(3):
            root[f"leg{i + 1}"].set_transform(segment_transform(attachments[i], truth.joint_positions[i]))
            root[f"drone{i + 1}"].set_transform(pose_transform(truth.drone_rotations[i], truth.drone_positions[i]))
            if thrust_world is not None:
                tip = truth.drone_positions[i] + THRUST_SCALE_M_PER_N * np.asarray(thrust_world[i], dtype=float)
                root[f"thrust{i + 1}"].set_transform(segment_transform(truth.drone_positions[i], tip))

    def show_scene(self, shapes) -> None:
        """Draw the scene's solids (`fpr_sim.view.scene_shapes.Shape`s), replacing any scene drawn before."""
        geometry = self._geometry
        scene = self.visualizer["fpr"]["scene"]
        scene.delete()
        # MeshCat's cylinders stand along their local y: turn y onto the shape's z
        y_to_z = pose_transform(_align_y(np.array([0.0, 0.0, 1.0])), np.zeros(3))
        for shape in shapes:
            r, g, b, alpha = shape.colour
            material = geometry.MeshLambertMaterial(color=int(r * 255) << 16 | int(g * 255) << 8 | int(b * 255),
                                                    opacity=alpha, transparent=alpha < 1.0)
            pose = pose_transform(shape.rotation, shape.position)
            if shape.kind == "box":
                scene[shape.name].set_object(geometry.Box(shape.size.tolist()), material)
            else:
                scene[shape.name].set_object(geometry.Cylinder(float(shape.size[2]), float(shape.size[0]) / 2.0),
                                             material)
                pose = pose @ y_to_z
            scene[shape.name].set_transform(pose)

    def show_contact_force(self, origin, force) -> None:
        """The contact force (3,) [N, world] as an arrow from the tool frame's origin (3,)."""
        root = self.visualizer["fpr"]
        if not self._contact_drawn:
            root["contact_force"].set_object(self._geometry.Cylinder(1.0, 0.008),
                                             self._geometry.MeshLambertMaterial(color=_CONTACT_COLOUR))
            self._contact_drawn = True
        origin = np.asarray(origin, dtype=float)
        root["contact_force"].set_transform(segment_transform(origin, origin + CONTACT_SCALE_M_PER_N
                                                              * np.asarray(force, dtype=float)))

    def show_paths(self, desired: np.ndarray | None = None, actual: np.ndarray | None = None) -> None:
        """Draw the desired and actual platform paths, (n, 3) world points each (None: leave as drawn)."""
        geometry = self._geometry
        for name, points, colour in (("desired", desired, _DESIRED_COLOUR), ("actual", actual, _ACTUAL_COLOUR)):
            if points is not None and len(points) >= 2:
                self.visualizer["fpr"]["path"][name].set_object(geometry.Line(
                    geometry.PointsGeometry(decimated(points).T), geometry.LineBasicMaterial(color=colour)))


def drone_thrust_vectors(q: np.ndarray, thrust: np.ndarray) -> np.ndarray:
    """(3, 3) world thrust vectors t_i = R_i [0, 0, u1_i] (eq. 23) from the paper coordinates and the thrusts u1."""
    from fpr_control.maths.rotations import bryant_rotation  # noqa: PLC0415

    return bryant_rotation(np.asarray(q, float)[9:].reshape(3, 3))[:, :, 2] * np.asarray(thrust, float)[:, None]


def _draw_frames(params: RobotParameters, connection, shapes=()) -> None:
    """The drawing process of `LiveRunView`: reports the URL, draws the scene's `shapes`, then the newest of the
    frames sent."""
    view = RobotView(params)
    view.show_scene(shapes)
    connection.send(view.url)
    actual: list = []
    while True:
        messages = [connection.recv()]
        while connection.poll():   # fell behind: keep the path points, draw only the newest state
            messages.append(connection.recv())
        pose, path_grew = None, False
        for message in messages:
            kind = message[0]
            if kind == "stop":
                return
            if kind == "desired":
                view.show_paths(desired=message[1])
            elif kind == "actual":   # the whole actual path
                actual = list(message[1])
                path_grew = True
            else:   # ("frame", q, thrust_world): a live state, on the actual path; ("pose", ...): a replayed one
                pose = message
                if kind == "frame":
                    actual.append(message[1][:3])
                    path_grew = True
        if pose is not None:
            view.show(pose[1], pose[2])
        if path_grew:
            view.show_paths(actual=np.array(actual))


class LiveRunView:
    """`fpr-paper-sim --view`: a frame per progress report of `ClosedLoop.run`, at most `rate_hz`, then a replay.

    The robot and the scene the tool touches are drawn by a process of its own (`_draw_frames`): the
    progress hook only copies the plant's current state and the controller's desired thrust vectors t_i^d
    (`loop.passive.setpoints.thrust_world`) into a pipe, between two compiled chunks of the loop,
    so the 1 kHz loop does not wait for the drawing. The desired path is the whole mission, drawn at
    the start; the actual one grows with the frames. `replay` then plays the recorded run at the
    pace of its simulated time. Use it as a context manager (`close` stops the drawing process).
    """

    def __init__(self, loop, rate_hz: float = 25.0) -> None:
        import multiprocessing  # noqa: PLC0415

        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        self.loop, self.period = loop, 1.0 / rate_hz
        context = multiprocessing.get_context("spawn")   # a fresh interpreter: no copy of the simulating one
        self._connection, theirs = context.Pipe()
        shapes = scene_shapes(loop.plant.scene)   # the true world's scene, moved by the plant's scene.offset
        self._process = context.Process(target=_draw_frames, args=(loop.plant_params, theirs, shapes), daemon=True,
                                        name="fpr-viewer")
        self._process.start()
        if not self._connection.poll(120):
            self.close()
            raise RuntimeError("the MeshCat viewer did not start within 120 s")
        self.url = self._connection.recv()
        times = np.arange(0.0, loop.mission.duration, 0.02)
        self._connection.send(("desired", loop.mission.evaluate(times, order=0)[0, :, :3]))
        self._last_frame = -np.inf
        self.show_current()

    def __enter__(self) -> "LiveRunView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._process.is_alive():
            self._connection.send(("stop",))
            self._process.join(10)
            if self._process.is_alive():
                self._process.kill()

    def show_current(self) -> None:
        q, _ = self.loop.coordinates()
        self._connection.send(("frame", q, self.loop.passive.setpoints.thrust_world.copy()))

    def progress(self, fraction: float) -> None:
        """The progress hook: sends a frame unless one was sent less than a display period ago."""
        now = time.perf_counter()
        if now - self._last_frame >= self.period or fraction >= 1.0:
            self._last_frame = now
            self.show_current()

    def replay(self, record, speed: float = 1.0) -> None:
        """Play `record` (a RunRecord) at `speed` times its simulated pace, a frame per display period."""
        if not speed > 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        self._connection.send(("actual", record.coordinates[:, :3].copy()))
        start, end = time.perf_counter(), record.time[-1]
        while True:
            simulated = (time.perf_counter() - start) * speed
            row = min(int(np.searchsorted(record.time, simulated)), len(record.time) - 1)
            q = record.coordinates[row]
            self._connection.send(("pose", q.copy(), drone_thrust_vectors(q, record.thrust[row])))
            if simulated >= end:
                return
            time.sleep(self.period)
