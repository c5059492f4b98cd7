"""The singularity map of Fig. 4 (fpr_control.maths.singularity_map): its grid's orientation, the singular cells, the
CLI."""
import numpy as np

from fpr_control.maths.kinematics import singularity_measure
from fpr_control.maths.singularity_map import check_nominal_workspace, main, signed_det_grid, singular_cells


def test_singular_cells_are_small_determinants_and_sign_changes_to_a_neighbour():
    signed = np.array([[1.0, 2.0, 0.1],
                       [-1.0, 3.0, 4.0]])
    mask = singular_cells(signed, threshold=0.5)
    # (0, 0) and (1, 0): det A changes sign between them; (0, 2): |det A| below the threshold
    np.testing.assert_array_equal(mask, [[True, False, True], [True, False, False]])


def test_the_grid_is_indexed_q3_then_q2_over_the_joint_range(params):
    axis, signed = signed_det_grid(-np.pi / 6, 7, params)
    np.testing.assert_allclose(axis[[0, -1]], [-np.pi / 2, np.pi / 2])
    assert signed.shape == (7, 7)
    for row, col in ((0, 6), (2, 5), (6, 1)):
        measure = singularity_measure(np.array([-np.pi / 6, axis[col], axis[row]]), params)
        np.testing.assert_allclose(abs(signed[row, col]), measure, rtol=1e-12)


def test_the_nominal_workspace_of_the_paper_is_singularity_free(params):
    workspace = check_nominal_workspace(params, points_per_axis=12)
    assert workspace["singularity_free"] and workspace["points"] == 12 ** 3
    assert workspace["min_abs_det"] > 0.0
    q = np.asarray(workspace["argmin"])
    assert np.all((q > -np.pi / 2) & (q < 0.0))
    np.testing.assert_allclose(singularity_measure(q, params), workspace["min_abs_det"], rtol=1e-12)


def test_the_cli_draws_the_map_and_reports_the_workspace(tmp_path, capsys):
    out = tmp_path / "map.png"
    assert main(["--resolution", "20", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    assert text.count("% of cells singular") == 4 and "is singularity-free" in text
