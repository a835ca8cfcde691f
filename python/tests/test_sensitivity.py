"""`sensitivity`, `Robot.fk` and `Robot.jacobian` against independent numpy computations."""

import numpy as np
import pytest

import gaincert

PANDA_URDF = "specs/panda/panda.urdf"
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def panda():
    return gaincert.Robot.from_urdf(PANDA_URDF, "panda_link0", "panda_hand_tcp")


def random_configurations(robot, count, seed):
    lim = robot.joint_limits
    rng = np.random.default_rng(seed)
    return lim[:, 0] + rng.random((count, robot.dof)) * (lim[:, 1] - lim[:, 0])


def test_sensitivity_equals_numpy_from_the_returned_jacobians(panda):
    kp = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    q = random_configurations(panda, 2000, seed=7)
    got = gaincert.sensitivity(panda, kp, q)
    jac = panda.jacobian(q)
    assert jac.shape == (2000, 3, 7)
    s = jac @ np.diag(1.0 / kp) @ jac.transpose(0, 2, 1)
    lam = np.linalg.eigvalsh(s)
    g = np.linalg.eigvalsh(jac @ jac.transpose(0, 2, 1))
    # Both sides round S's entries (about 7 products each) and its 3x3 eigenvalues: errors of
    # a few hundred eps of the largest eigenvalue; 1e4 eps leaves room without hiding a wrong
    # formula (which would be off by far more than 1e-12 relative).
    tol_s = 1e4 * EPS * lam[:, -1]
    assert np.all(np.abs(got["sigma_min_s"] - lam[:, 0]) <= tol_s)
    assert np.all(np.abs(got["sigma_max_s"] - lam[:, -1]) <= tol_s)
    np.testing.assert_allclose(got["sigma_min_j"] ** 2, g[:, 0], rtol=0, atol=1e4 * EPS * g[:, -1].max())
    np.testing.assert_allclose(got["manipulability"], np.sqrt(np.prod(g, axis=1)), rtol=1e-9)


def test_jacobian_is_the_derivative_of_fk(panda):
    q = random_configurations(panda, 5, seed=11)
    h = 1e-6
    for qk in q:
        jac = panda.jacobian(qk)
        fd = np.empty_like(jac)
        for i in range(panda.dof):
            e = np.zeros(panda.dof)
            e[i] = h
            fd[:, i] = (panda.fk(qk + e) - panda.fk(qk - e)) / (2 * h)
        # Central differences: O(h^2 * reach) truncation (~1e-12 m) plus eps * reach / h
        # rounding (~1e-10): 1e-8 m/rad bounds both.
        np.testing.assert_allclose(fd, jac, rtol=0, atol=1e-8)


def test_one_configuration_and_any_memory_layout_give_the_same_numbers(panda):
    kp = np.full(7, 300.0)
    q = random_configurations(panda, 50, seed=3)
    batch = gaincert.sensitivity(panda, kp, q)
    fortran = gaincert.sensitivity(panda, kp, np.asfortranarray(q))
    strided = gaincert.sensitivity(panda, kp, np.repeat(q, 2, axis=0)[::2])
    for key, values in batch.items():
        np.testing.assert_array_equal(values, fortran[key])
        np.testing.assert_array_equal(values, strided[key])
        single = gaincert.sensitivity(panda, kp, q[17])[key]
        assert isinstance(single, float) and single == values[17]
    assert panda.fk(q).shape == (50, 3)
    np.testing.assert_array_equal(panda.fk(q)[4], panda.fk(q[4]))


def test_planar_study_robot_matches_the_closed_form_of_a_2r_arm():
    study = gaincert.Study.load("specs/umn/study.json")
    robot = study.robot
    assert robot.dof == 2
    q = np.array([[0.5, -1.5], [0.1, -0.3], [1.0, -2.0]])
    jac = robot.jacobian(q, task="planar_xy")
    # Closed form of a planar 2R arm: det J = l1 l2 sin(q2), whatever the link lengths, so the
    # ratio det J / sin(q2) is the same for every configuration.
    ratio = np.linalg.det(jac) / np.sin(q[:, 1])
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    got = gaincert.sensitivity(robot, study.kp, q, task="planar_xy")
    s = jac @ np.diag(1.0 / study.kp) @ jac.transpose(0, 2, 1)
    np.testing.assert_allclose(got["sigma_min_s"] * got["sigma_max_s"], np.linalg.det(s), rtol=1e-10)
