"""The MeshCat view: body placements from the plant against the paper's geometry, and the page in a real browser."""
import os

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import bryant_rotation
from fpr_sim.view.viewer import RobotView, decimated, segment_transform

CHROMIUM = '/usr/bin/chromium'


class RecordingVisualizer:
    """Stands in for meshcat.Visualizer: keeps the last object and transform set at each path."""

    def __init__(self, store=None, path=()):
        self.store = {} if store is None else store
        self.path = path

    def __getitem__(self, name):
        return RecordingVisualizer(self.store, self.path + (name,))

    def set_object(self, geometry, material=None):
        self.store.setdefault('/'.join(self.path), {})['object'] = geometry

    def set_transform(self, matrix):
        self.store.setdefault('/'.join(self.path), {})['transform'] = np.array(matrix)

    def delete(self):
        prefix = '/'.join(self.path)
        for key in [key for key in self.store if key == prefix or key.startswith(prefix + '/')]:
            del self.store[key]

    def url(self):
        return 'http://127.0.0.1:0/static/'


def flying_configuration():
    q = np.zeros(18)
    q[:6] = [0.3, -0.2, 1.1, 0.1, -0.05, 0.4]
    q[6:9] = [-0.9, -0.7, -1.1]
    q[9:] = np.tile([0.05, -0.1, 0.2], 3)
    return q


def paper_leg_tips(params, q):
    """O_i = O_p + R_p (R_i + l_leg (cos q_i u_i - sin q_i z_p)) (docs/conventions.md)."""
    rotation = bryant_rotation(q[3:6])
    tips = []
    for gamma, angle in zip(params.attachment_angles, q[6:9]):
        u = np.array([np.cos(gamma), np.sin(gamma), 0.0])
        local = params.platform_radius * u + params.leg_length * (
            np.cos(angle) * u - np.sin(angle) * np.array([0, 0, 1.0])
        )
        tips.append(q[:3] + rotation @ local)
    return np.array(tips)


def test_a_segment_places_the_unit_cylinder_from_start_to_end():
    start, end = np.array([0.1, -0.3, 0.7]), np.array([-0.4, 0.2, 1.5])
    transform = segment_transform(start, end)
    ends = transform @ np.array([[0, -0.5, 0, 1], [0, 0.5, 0, 1]]).T
    np.testing.assert_allclose(ends[:3].T, [start, end], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(transform[:3, 0]), 1.0)   # the radius is not scaled


def test_decimation_keeps_the_ends_and_at_most_the_count():
    points = np.arange(30000, dtype=float).reshape(-1, 3)
    kept = decimated(points, most=100)
    assert len(kept) <= 100 and (kept[0] == points[0]).all() and (kept[-1] == points[-1]).all()


def test_the_view_places_legs_drones_and_thrusts_where_the_paper_geometry_puts_them():
    params = RobotParameters()
    visualizer = RecordingVisualizer()
    view = RobotView(params, visualizer)
    q = flying_configuration()
    thrust = np.array([[1.0, 2.0, 30.0], [0.0, -1.0, 28.0], [2.0, 0.0, 31.0]])
    view.show(q, thrust)

    tips = paper_leg_tips(params, q)
    rotations = bryant_rotation(q[9:].reshape(3, 3))
    for i in range(3):
        drone = visualizer.store[f'fpr/drone{i + 1}']['transform']
        np.testing.assert_allclose(drone[:3, 3], tips[i], atol=1e-9)          # joint offset 0: the tip
        np.testing.assert_allclose(drone[:3, :3], rotations[i], atol=1e-9)
        leg = visualizer.store[f'fpr/leg{i + 1}']['transform']
        np.testing.assert_allclose(leg @ [0, 0.5, 0, 1], [*tips[i], 1], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(leg[:3, 1]), params.leg_length, rtol=1e-9)
        arrow = visualizer.store[f'fpr/thrust{i + 1}']['transform']
        np.testing.assert_allclose((arrow @ [0, 0.5, 0, 1])[:3] - (arrow @ [0, -0.5, 0, 1])[:3],
                                   0.02 * thrust[i], atol=1e-9)


def browser_or_skip():
    if os.path.exists(CHROMIUM):
        return CHROMIUM
    if os.environ.get('CI') == 'true':
        pytest.fail(f'{CHROMIUM} is missing under CI: .ci/run installs it (apt package chromium)')
    pytest.skip(f'no {CHROMIUM} (apt-get install chromium); playwright drives the system browser')


@pytest.mark.slow
def test_the_page_shows_the_robots_bodies_and_they_move_with_the_state():
    executable = browser_or_skip()
    playwright_api = pytest.importorskip('playwright.sync_api')
    params = RobotParameters()
    view = RobotView(params)
    q = flying_configuration()
    view.show(q, np.tile([0.0, 0.0, 30.0], (3, 1)))
    view.show_paths(desired=np.array([[0, 0, 1.0], [0.5, 0, 1.2]]), actual=np.array([[0, 0, 1.0], [0.4, 0, 1.1]]))
    names = ['platform', 'leg1', 'leg2', 'leg3', 'drone1', 'drone2', 'drone3', 'thrust1', 'thrust2', 'thrust3']
    position_of = "(name) => Array.from(viewer.scene_tree.find(['meshcat', 'fpr', name]).object.matrix.elements)"
    try:
        with playwright_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=executable, args=['--no-sandbox', '--use-gl=swiftshader']
            )
            try:
                page = browser.new_page()
                page.goto(view.url)
                page.wait_for_function("() => typeof viewer !== 'undefined' && "
                                       "viewer.scene.getObjectByName('drone3') !== undefined", timeout=60000)
                for name in names + ['desired', 'actual']:
                    assert page.evaluate(f"() => viewer.scene.getObjectByName('{name}') !== undefined"), name
                before = np.array(page.evaluate(position_of, 'drone1')).reshape(4, 4).T   # three.js: column-major
                np.testing.assert_allclose(before[:3, 3], paper_leg_tips(params, q)[0], atol=1e-5)

                moved = q.copy()
                moved[:3] += [0.5, 0.25, -0.3]
                view.show(moved)
                page.wait_for_function(f"(name) => Math.abs(({position_of})(name)[12] - {before[0, 3] + 0.5}) < 1e-4",
                                       arg='drone1', timeout=30000)
                after = np.array(page.evaluate(position_of, 'drone1')).reshape(4, 4).T
                np.testing.assert_allclose(after[:3, 3], paper_leg_tips(params, moved)[0], atol=1e-5)
            finally:
                browser.close()
    finally:
        view.visualizer.window.server_proc.kill()


def hole_scene_shapes():
    from fpr_sim.plant.scene import load_scene
    from fpr_sim.view.scene_shapes import scene_shapes

    return scene_shapes(load_scene('hole'))


def test_the_view_draws_the_scene_s_solids_where_they_are_and_replaces_an_old_scene():
    """hole.yaml: the floor at z = -0.27, the block's face at z = -0.17 (10 cm thick), the hole 5 cm deep."""
    visualizer = RecordingVisualizer()
    view = RobotView(RobotParameters(), visualizer)
    visualizer.store['fpr/scene/stale'] = {'object': None}
    view.show_scene(hole_scene_shapes())
    assert sorted(k for k in visualizer.store if k.startswith('fpr/scene/')) == [
        'fpr/scene/block1', 'fpr/scene/hole1', 'fpr/scene/plane1']
    floor = visualizer.store['fpr/scene/plane1']
    np.testing.assert_allclose((floor['transform'] @ [0, 0, 0.005, 1])[:3], [0.0, 0.0, -0.27], atol=1e-12)
    np.testing.assert_allclose(visualizer.store['fpr/scene/block1']['transform'][:3, 3], [0.0, 0.0, -0.22],
                               atol=1e-12)
    hole = visualizer.store['fpr/scene/hole1']
    np.testing.assert_allclose(hole['transform'][:3, 3], [0.0, 0.0, -0.195], atol=1e-12)
    # MeshCat's cylinder stands along its y: the drawn one along the hole's axis (world z), 5 cm, radius 12 mm
    np.testing.assert_allclose(hole['transform'][:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    assert (hole['object'].height, hole['object'].radiusTop) == (0.05, 0.012)


def test_the_contact_force_is_an_arrow_from_the_tool_frame_s_origin():
    visualizer = RecordingVisualizer()
    view = RobotView(RobotParameters(), visualizer)
    origin, force = np.array([0.3, 0.0, -0.1]), np.array([-4.0, 1.0, 2.0])
    view.show_contact_force(origin, force)
    arrow = visualizer.store['fpr/contact_force']['transform']
    np.testing.assert_allclose((arrow @ [0, -0.5, 0, 1])[:3], origin, atol=1e-12)
    np.testing.assert_allclose((arrow @ [0, 0.5, 0, 1])[:3], origin + 0.05 * force, atol=1e-12)


@pytest.mark.slow
def test_the_page_shows_the_scene_s_solids_where_they_are():
    executable = browser_or_skip()
    playwright_api = pytest.importorskip('playwright.sync_api')
    view = RobotView(RobotParameters())
    view.show(flying_configuration())
    view.show_scene(hole_scene_shapes())
    matrix = "(name) => Array.from(viewer.scene_tree.find(['meshcat', 'fpr', 'scene', name]).object.matrix.elements)"
    try:
        with playwright_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=executable,
                                                 args=['--no-sandbox', '--use-gl=swiftshader'])
            try:
                page = browser.new_page()
                page.goto(view.url)
                page.wait_for_function("() => typeof viewer !== 'undefined' && "
                                       "viewer.scene.getObjectByName('hole1') !== undefined", timeout=60000)
                for name, centre in (('plane1', [0.0, 0.0, -0.275]), ('block1', [0.0, 0.0, -0.22]),
                                     ('hole1', [0.0, 0.0, -0.195])):
                    placed = np.array(page.evaluate(matrix, name)).reshape(4, 4).T   # three.js: column-major
                    np.testing.assert_allclose(placed[:3, 3], centre, atol=1e-6)
            finally:
                browser.close()
    finally:
        view.visualizer.window.server_proc.kill()
