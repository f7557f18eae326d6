"""5th-order segments: boundary conditions, derivatives by finite differences."""

import numpy as np
import pinocchio as pin

from hule_viz.sim.trajectory import CartesianPath, JointSegment, quintic, square_path


def test_quintic_boundaries_and_derivatives() -> None:
    assert quintic(0.0) == (0.0, 0.0, 0.0)
    assert quintic(1.0) == (1.0, 0.0, 0.0)
    h = 1e-6
    for tau in np.linspace(0.05, 0.95, 7):
        _, ds, dds = quintic(tau)
        assert abs((quintic(tau + h)[0] - quintic(tau - h)[0]) / (2 * h) - ds) < 1e-6
        assert abs((quintic(tau + h)[1] - quintic(tau - h)[1]) / (2 * h) - dds) < 1e-5
    assert abs(quintic(0.5)[1] - 1.875) < 1e-12  # peak speed 15/8 of the mean


def test_cartesian_path_velocity_matches_differences() -> None:
    rng = np.random.default_rng(1)
    R0 = pin.exp3(rng.normal(size=3))
    R1 = pin.exp3(rng.normal(size=3) * 0.3) @ R0
    path = CartesianPath(np.array([[0, 0, 0], [0.1, -0.2, 0.05]]), np.array([R0, R1]), 2.0, 1.0)
    h = 1e-6
    for t in (1.3, 2.0, 2.7):
        x0, Ra, _, _ = path(t - h)
        x1, Rb, _, _ = path(t + h)
        np.testing.assert_allclose((x1 - x0) / (2 * h), path(t)[2][:3], atol=1e-6)
        w = pin.log3(Rb @ Ra.T) / (2 * h)  # world angular velocity
        np.testing.assert_allclose(w, path(t)[2][3:], atol=1e-5)
    _, R, xd, _ = path(10.0)
    np.testing.assert_allclose(R, R1, atol=1e-12)
    assert not xd.any()


def test_square_path_corners_and_joint_segment() -> None:
    p0 = np.array([0.3, 0.0, -0.3])
    sq = square_path(p0, np.eye(3), 0.1, 1.0, 0.0)
    np.testing.assert_allclose(sq(1.0)[0], p0 + [0, 0, -0.1])
    np.testing.assert_allclose(sq(2.0)[0], p0 + [0, 0.1, -0.1])
    np.testing.assert_allclose(sq(4.0)[0], p0)
    seg = JointSegment(np.zeros(2), np.ones(2), 2.0)
    q, qd, qdd = seg(2.0)
    np.testing.assert_allclose(q, 1.0)
    assert not qd.any() and not qdd.any()
