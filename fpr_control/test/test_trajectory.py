"""Rest-to-rest 9th-degree segments, mission files and the mission check."""
from pathlib import Path

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters

from fpr_control.maths.trajectory import (
    CHECK_CHUNK_SAMPLES,
    MAX_MISSION_DURATION_S,
    MAX_SEGMENTS,
    Mission,
    MissionError,
    blend,
    check_mission,
    concatenate_segments,
)

CONFIG = Path(__file__).resolve().parents[2] / "fpr_control" / "config"


def test_blend_is_rest_to_rest_up_to_snap():
    ends = blend(np.array([0.0, 1.0]), order=4)
    np.testing.assert_allclose(ends[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(ends[1:], 0.0, atol=1e-9)


def test_blend_derivatives_match_finite_differences():
    u, h = np.linspace(0.05, 0.95, 19), 1e-6
    values = blend(u, order=4)
    for k in range(4):
        numeric = (blend(u + h, order=4)[k] - blend(u - h, order=4)[k]) / (2 * h)
        np.testing.assert_allclose(values[k + 1], numeric, atol=1e-4)


def test_mission_is_continuous_and_its_derivatives_consistent():
    mission = Mission.from_yaml(CONFIG / "mission_paper.yaml")
    t, h = np.linspace(0.0, mission.duration, 2001), 1e-5
    values = mission.evaluate(t, order=2)
    for k in range(2):
        numeric = (mission.evaluate(t + h, order=2)[k] - mission.evaluate(t - h, order=2)[k]) / (2 * h)
        np.testing.assert_allclose(values[k + 1], numeric, atol=1e-4)
    np.testing.assert_allclose(mission.evaluate(0.0, order=0)[0], mission.start)
    np.testing.assert_allclose(mission.evaluate(mission.duration + 5.0, order=1)[0], mission.waypoints[-1])
    np.testing.assert_allclose(mission.evaluate(mission.duration + 5.0, order=1)[1], 0.0)


def test_mapping_waypoints_change_only_named_coordinates():
    mission = Mission.from_dict({"start": [0.0] * 6 + [-0.5] * 3,
                                 "segments": [{"to": {"x": 1.0}, "duration": 2}, {"to": {"q2": -0.7}, "duration": 1}]})
    np.testing.assert_allclose(mission.waypoints, [[1, 0, 0, 0, 0, 0, -0.5, -0.5, -0.5],
                                                   [1, 0, 0, 0, 0, 0, -0.5, -0.7, -0.5]])
    np.testing.assert_allclose(mission.evaluate(1.0, order=0)[0][0], 0.5)  # s(1/2) = 1/2 by symmetry


@pytest.mark.parametrize("document, words", [
    ({"segments": []}, "malformed"),
    ({"start": [0.0] * 8}, "9 coordinates"),
    ({"start": [0.0] * 9, "segments": [{"to": {"w": 1}, "duration": 1}]}, "unknown coordinate 'w'"),
    ({"start": [0.0] * 9, "segments": [{"to": {"x": 1}, "duration": -1}]}, "segment 1: duration"),
    ({"start": [float("nan")] * 9}, "NaN"),
])
def test_malformed_missions_are_refused(document, words):
    with pytest.raises(MissionError, match=words):
        Mission.from_dict(document)


def test_shipped_missions_pass_the_check(params):
    for name in ("mission_paper.yaml", "mission_short.yaml"):
        check_mission(Mission.from_yaml(CONFIG / name), params)


def test_mission_through_a_singularity_is_refused_naming_segment_and_time(params):
    start = [0.0] * 6 + [-0.8] * 3
    mission = concatenate_segments(start, [0.0] * 6 + [-0.8] * 3 + [0.0] * 6 + [0.3] * 3, [1.0, 4.0])
    with pytest.raises(MissionError, match=r"segment 2 at t = .* \|det A\| = .* below the singularity threshold"):
        check_mission(mission, params)


def test_mission_beyond_the_joint_limit_is_refused(params):
    mission = concatenate_segments([0.0] * 6 + [-0.8] * 3, [0.0] * 6 + [-1.7, -0.8, -0.8], [2.0])
    with pytest.raises(MissionError, match=r"segment 1 at t = .*\|q1\| = .* exceeds the joint limit"):
        check_mission(mission, params)


@pytest.mark.parametrize("build, words", [
    (lambda: Mission.from_dict({"start": [0.0] * 6 + [-0.8] * 3, "segments": []}), "no segments"),
    (lambda: concatenate_segments([0.0] * 6 + [-0.8] * 3, [], []), "no segments"),
    (lambda: concatenate_segments([0.0] * 6 + [-0.8] * 3, [0.0] * 9 * (MAX_SEGMENTS + 1),
                                  [0.01] * (MAX_SEGMENTS + 1)), "more than the 10000"),
])
def test_a_mission_without_segments_or_with_too_many_is_refused(build, words):
    with pytest.raises(MissionError, match=words):
        build()


@pytest.mark.parametrize("durations, words", [
    ([1e-6], "segment 1: duration 1e-06 s is shorter than one control step"),
    ([1.0, 5e-4], "segment 2: duration 0.0005 s is shorter than one control step"),
    ([MAX_MISSION_DURATION_S + 1.0], "longer than the 600 s"),
    ([1e12], "longer than the 600 s"),
    ([MAX_MISSION_DURATION_S / 2] * 3, "longer than the 600 s"),
])
def test_a_mission_too_short_or_too_long_to_fly_is_refused_before_any_sampling(params, durations, words):
    start = [0.0] * 6 + [-0.8] * 3
    mission = concatenate_segments(start, start * len(durations), durations)
    with pytest.raises(MissionError, match=words):
        check_mission(mission, params)


def test_the_check_runs_in_chunks_and_still_finds_a_late_violation(params):
    start = [0.0] * 6 + [-0.8] * 3
    far = [0.0] * 6 + [0.3] * 3
    # 9 minutes of hold, then a move through a singularity: far past the first chunk of samples.
    mission = concatenate_segments(start, start + far, [540.0, 4.0])
    assert mission.duration * 200 > 5 * CHECK_CHUNK_SAMPLES
    with pytest.raises(MissionError, match=r"segment 2 at t = 54\d\.\d+ s: \|det A\|"):
        check_mission(mission, params)
    check_mission(concatenate_segments(start, start, [params.dt]), params)  # one step is enough


@pytest.mark.parametrize("count", [4, 6])
def test_the_paper_mission_adapted_to_n_legs_repeats_the_three_legs_and_passes_the_checks(count):
    """for_drones: leg i follows the paper's leg ((i - 1) mod 3) + 1, the platform's motion unchanged, exactly; the
    adapted mission passes check_mission at N (the measure of N stays above the threshold), the three-leg one is
    refused there naming the leg count."""
    from fpr_control.common.config_files import config_path
    paper = Mission.from_yaml(config_path("mission_paper.yaml"))
    adapted = paper.for_drones(count)
    times = np.linspace(0.0, paper.duration, 301)
    expected = paper.evaluate(times, order=2)
    np.testing.assert_array_equal(adapted.evaluate(times, order=2),
                                  expected[..., list(range(6)) + [6 + i % 3 for i in range(count)]])
    params = RobotParameters().replace(drone_count=count)
    check_mission(adapted, params)
    with pytest.raises(MissionError, match="prescribes 3 leg angles"):
        check_mission(paper, params)
    assert paper.for_drones(3) is paper
