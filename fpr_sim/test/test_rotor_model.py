"""Quad-X rotor model against closed forms (hover, single-rotor moments, the lag, bad outputs) and PX4's allocation."""
import math

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_sim.px4.hil_config import HilConfig, ParameterError, RotorParameters
from fpr_sim.px4.rotor_model import QuadXRotors, px4_parameters

from px4_control_allocation import Px4QuadXAllocation, ca_rotor_parameters

ROTOR = RotorParameters(arm_length=0.25, max_rotor_thrust=15.0, thrust_curve=0.0, drag_torque_coefficient=0.05,
                        motor_time_constant=0.02)
D = 0.25 / math.sqrt(2.0)


def test_hover_output_of_the_shipped_parameters_holds_one_drone_share_of_the_weight():
    config = HilConfig.from_yaml(config_path("px4_sitl.yaml", "fpr_sim"))
    params = RobotParameters.from_yaml(config_path("params.yaml"))
    rotors = QuadXRotors(config.rotor)
    weight = (params.drone_mass + params.leg_mass + params.platform_mass / 3.0) * params.gravity
    outputs = rotors.outputs_for(weight, np.zeros(3))
    # Closed form (linear thrust curve): four equal rotors, u = W / (4 T_max).
    np.testing.assert_allclose(outputs, weight / (4.0 * config.rotor.max_rotor_thrust), rtol=1e-12)
    rotors.command(outputs)
    for _ in range(2000):  # 2 s of 1 ms steps: 100 time constants
        rotors.advance(1e-3)
    u1, tau = rotors.wrench()
    assert u1 == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(tau, 0.0, atol=1e-9)


@pytest.mark.parametrize("rotor, expected", [
    # rotor i alone at thrust T: FLU torque = (y_flu T, -x_flu T, -KM_frd T); positions FRD -> FLU flip y.
    (0, (-D, -D, -0.05)),   # front-right CCW: roll left (-x), pitch nose up (-y in FLU), yaw reaction CW
    (1, (D, D, -0.05)),     # rear-left CCW
    (2, (D, -D, 0.05)),     # front-left CW
    (3, (-D, D, 0.05)),     # rear-right CW
])
def test_single_rotor_moment_matches_the_lever_arm_and_the_spin(rotor, expected):
    thrusts = np.zeros(4)
    thrusts[rotor] = 2.0
    u1, tau = QuadXRotors(ROTOR).wrench(thrusts)
    assert u1 == pytest.approx(2.0)
    np.testing.assert_allclose(tau, 2.0 * np.array(expected), atol=1e-12)


def test_front_rotors_up_pitch_the_nose_up_and_ccw_rotors_yaw_the_body_clockwise():
    rotors = QuadXRotors(ROTOR)
    _, front = rotors.wrench([1.0, 0.0, 1.0, 0.0])
    assert front[1] < 0.0 and abs(front[0]) < 1e-12  # FLU pitch about +y_left: nose up is negative
    _, ccw = rotors.wrench([1.0, 1.0, 0.0, 0.0])
    assert ccw[2] < 0.0 and np.allclose(ccw[:2], 0.0)  # reaction of CCW rotors: clockwise from above


def test_inverse_mixer_round_trips_any_reachable_wrench_and_the_thrust_curve():
    curved = QuadXRotors(RotorParameters(0.3, 10.0, 0.4, 0.02, 0.0))
    outputs = np.array([0.2, 0.7, 0.45, 0.9])
    curved.command(outputs)
    curved.advance(1e-3)  # no lag: the thrusts are the targets at once
    relative = 0.6 * outputs + 0.4 * outputs ** 2
    np.testing.assert_allclose(curved.thrusts, 10.0 * relative, rtol=1e-12)
    u1, tau = curved.wrench()
    np.testing.assert_allclose(curved.outputs_for(u1, tau), outputs, rtol=1e-9)


def test_first_order_lag_reaches_one_minus_one_over_e_after_one_time_constant():
    rotors = QuadXRotors(ROTOR)
    rotors.command([1.0, 1.0, 1.0, 1.0])
    for _ in range(20):
        rotors.advance(1e-3)  # 20 ms = one time constant
    np.testing.assert_allclose(rotors.thrusts, 15.0 * (1.0 - math.exp(-1.0)), rtol=1e-12)


@pytest.mark.parametrize("outputs", [[0.5, 0.5, 0.5], [0.5, math.nan, 0.5, 0.5], [0.5, 1.5, 0.5, 0.5],
                                     [0.5, math.inf, 0.5, 0.5]])
def test_bad_outputs_are_refused_and_the_previous_command_kept(outputs):
    rotors = QuadXRotors(ROTOR)
    rotors.command([0.4] * 4)
    with pytest.raises(ValueError, match="motor outputs"):
        rotors.command(outputs)
    np.testing.assert_allclose(rotors.target, 6.0)


def test_negative_outputs_give_no_thrust():
    np.testing.assert_allclose(QuadXRotors(ROTOR).thrust_targets([-0.5, 0.0, 0.5, -1.0]), [0.0, 0.0, 7.5, 0.0])


def test_parameter_file_typo_and_range_are_refused(tmp_path):
    text = config_path("px4_sitl.yaml", "fpr_sim").read_text()
    (tmp_path / "typo.yaml").write_text(text.replace("arm_length:", "arm_lenght:"))
    with pytest.raises(ParameterError, match="arm_lenght.*did you mean 'rotor.arm_length'"):
        HilConfig.from_yaml(tmp_path / "typo.yaml")
    (tmp_path / "range.yaml").write_text(text.replace("motor_time_constant: 0.02", "motor_time_constant: -1"))
    with pytest.raises(ParameterError, match="rotor.motor_time_constant"):
        HilConfig.from_yaml(tmp_path / "range.yaml")
    (tmp_path / "port.yaml").write_text(text.replace("base_port: 4560", "base_port: 4560.5"))
    with pytest.raises(ParameterError, match="link.base_port.*integer"):
        HilConfig.from_yaml(tmp_path / "port.yaml")


def test_px4_parameters_are_the_readme_geometry_of_the_iris_numbering():
    # The values docs/px4.md step 8 lists for PX4 (quad-X, arm 0.25 m: 0.25 / sqrt 2 = 0.1768 m per axis, KM 0.05):
    # rotor 0 front-right, 1 rear-left (both CCW, KM > 0), 2 front-left, 3 rear-right (CW, KM < 0), FRD.
    expected = {"CA_ROTOR_COUNT": 4, "THR_MDL_FAC": 0.0,
                "CA_ROTOR0_PX": 0.1768, "CA_ROTOR0_PY": 0.1768, "CA_ROTOR0_KM": 0.05,
                "CA_ROTOR1_PX": -0.1768, "CA_ROTOR1_PY": -0.1768, "CA_ROTOR1_KM": 0.05,
                "CA_ROTOR2_PX": 0.1768, "CA_ROTOR2_PY": -0.1768, "CA_ROTOR2_KM": -0.05,
                "CA_ROTOR3_PX": -0.1768, "CA_ROTOR3_PY": 0.1768, "CA_ROTOR3_KM": -0.05}
    values = px4_parameters(ROTOR)
    assert sorted(values) == sorted(expected)
    for name, value in expected.items():
        assert values[name] == pytest.approx(value, abs=5e-5), name


def test_px4_parameters_block_is_read_and_a_bad_name_value_or_rotor_key_is_refused(tmp_path):
    shipped = HilConfig.from_yaml(config_path("px4_sitl.yaml", "fpr_sim"))
    assert dict(shipped.px4_parameters) == {"MC_ROLL_P": 12.0, "MC_PITCH_P": 12.0}
    text = config_path("px4_sitl.yaml", "fpr_sim").read_text()
    assert "    MC_PITCH_P: 12.0\n" in text
    for line, message in [("    mc_pitch_p: 12.0\n", "not a PX4 parameter name"),
                          ("    MC_PITCH_P_FAR_TOO_LONG: 12.0\n", "not a PX4 parameter name"),
                          ("    MC_PITCH_P: fast\n", "MC_PITCH_P' = 'fast'; expected a finite number"),
                          ("    MC_PITCH_P: .nan\n", "expected a finite number"),
                          ("    CA_ROTOR0_PX: 0.2\n", "set from the rotor block")]:
        (tmp_path / "bad.yaml").write_text(text.replace("    MC_PITCH_P: 12.0\n", line))
        with pytest.raises(ParameterError, match=message):
            HilConfig.from_yaml(tmp_path / "bad.yaml")
    (tmp_path / "typo.yaml").write_text(text.replace("  px4_parameters:", "  px4_paramters:"))
    with pytest.raises(ParameterError, match="unknown parameters.*'px4_paramters.MC_ROLL_P'"):
        HilConfig.from_yaml(tmp_path / "typo.yaml")


@pytest.mark.parametrize("rotor", [ROTOR, RotorParameters(0.3, 10.0, 0.4, 0.02, 0.0)], ids=["linear", "curved"])
def test_px4s_allocation_written_apart_and_the_rotor_model_agree_on_every_wrench(rotor):
    """The independent check of the plant's mixer: PX4's allocation (the fake PX4's, from PX4's geometry) of a
    commanded thrust and FRD torque, through the rotor model, gives that wrench back in FLU."""
    allocation, rotors = Px4QuadXAllocation(rotor), QuadXRotors(rotor)
    hover = 2.0 * rotor.max_rotor_thrust
    commands = [(hover, (0.0, 0.0, 0.0)), (hover, (0.3, 0.0, 0.0)), (hover, (0.0, -0.3, 0.0)),
                (hover, (0.0, 0.0, 0.1)), (0.5 * hover, (-0.2, 0.25, -0.05)), (1.5 * hover, (0.1, 0.1, 0.05))]
    for thrust, torque_frd in commands:
        outputs = allocation.outputs(thrust, torque_frd)
        assert np.all((outputs > 0.0) & (outputs < 1.0)), (thrust, torque_frd, outputs)  # not saturated
        u1, tau_flu = rotors.wrench(rotors.thrust_targets(outputs))
        assert u1 == pytest.approx(thrust, rel=1e-9)
        # FRD -> FLU by hand (x forward kept, y and z flipped), apart from fpr_control.interface.frames too.
        np.testing.assert_allclose(tau_flu, np.array(torque_frd) * [1.0, -1.0, -1.0], atol=1e-9)


def test_px4s_rotor_parameters_written_apart_are_the_ones_the_rotor_model_sets_on_px4():
    expected = ca_rotor_parameters(ROTOR)
    values = {name: value for name, value in px4_parameters(ROTOR).items() if name.startswith("CA_ROTOR")}
    assert values == pytest.approx(expected, abs=1e-12)
