"""
The UR5e URDF (config/robots/ur5e.urdf) through UrdfArm, against the maker's numbers.

The oracles are built here from Universal Robots' published table (DH a, d, alpha, link
masses, centres of mass in DH frame i) and the inertia tensors of UR's ROS 2 description,
typed in again from the sources (not read from the URDF), with a plain numpy DH chain
T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).  Sources: the URDF's header comment.
"""

import os

from cnf_fuzzy_ros.model.urdf_model import UrdfArm
import numpy as np
import pytest

UR5E_URDF = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots',
                         'ur5e.urdf')
N_STATES = 200
GRAVITY = 9.81  # m/s^2, Pinocchio's default |g| (checked below)

JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
          'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint')
# UR article "DH Parameters for calculations of kinematics and dynamics", table UR5e
DH_A = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
DH_D = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
MASSES = np.array([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
COM_IN_DH_FRAME = np.array([[0.0, -0.02561, 0.00193], [0.2125, 0.0, 0.11336],
                            [0.15, 0.0, 0.0265], [0.0, -0.0018, 0.01634],
                            [0.0, 0.0018, 0.01634], [0.0, 0.0, -0.001159]])
# Universal_Robots_ROS2_Description 2.4.5, config/ur5e/physical_parameters.yaml:
# (ixx, ixy, ixz, iyy, iyz, izz) about the COM, in DH frame i axes
TENSORS = [(0.00700210, 0.00000073, -0.00001053, 0.00648091, 0.00049994, 0.00657286),
           (0.01505885, -0.00005400, 0.00000563, 0.33388086, -0.00000181, 0.33247207),
           (0.00399632, -0.00001365, 0.00137272, 0.07879254, -0.00000660, 0.07848510),
           (0.00165491, -0.00000282, -0.00000438, 0.00135962, 0.00010157, 0.00126279),
           (0.00135617, -0.00000274, 0.00000444, 0.00127827, -0.00005048, 0.00096614),
           (0.00018694, 0.00000006, -0.00000017, 0.00018908, -0.00000092, 0.00025756)]
# joint_limits.yaml of the same release (UR5e User Manual v5.8, "Max. joint torques")
EFFORT_LIMITS = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
SPEED_LIMIT = np.pi  # 180 deg/s, every joint


@pytest.fixture(scope='module')
def ur5e():
    return UrdfArm(urdf_path=UR5E_URDF)


def rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homogeneous(rotation, translation):
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rotation, translation
    return t


def dh_frames(q):
    """Return DH frames 0..6 in the base frame: T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(al_i)."""
    frames = [np.eye(4)]
    for qi, a, d, alpha in zip(q, DH_A, DH_D, DH_ALPHA):
        step = (homogeneous(rot_z(qi), np.zeros(3)) @ homogeneous(np.eye(3), [0.0, 0.0, d])
                @ homogeneous(np.eye(3), [a, 0.0, 0.0]) @ homogeneous(rot_x(alpha), np.zeros(3)))
        frames.append(frames[-1] @ step)
    return frames


def com_jacobians(q):
    """Per link: COM position, rotation of DH frame i, linear and angular Jacobians."""
    frames = dh_frames(q)
    links = []
    for i in range(6):
        frame = frames[i + 1]
        com = frame[:3, :3] @ COM_IN_DH_FRAME[i] + frame[:3, 3]
        j_lin, j_ang = np.zeros((3, 6)), np.zeros((3, 6))
        for j in range(i + 1):  # joint j + 1 turns about z of DH frame j
            axis, origin = frames[j][:3, 2], frames[j][:3, 3]
            j_lin[:, j] = np.cross(axis, com - origin)
            j_ang[:, j] = axis
        links.append((com, frame[:3, :3], j_lin, j_ang))
    return links


def hand_inertia(q):
    """M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i (kinetic energy of the links)."""
    m = np.zeros((6, 6))
    for (_, rotation, j_lin, j_ang), mass, t in zip(com_jacobians(q), MASSES, TENSORS):
        ixx, ixy, ixz, iyy, iyz, izz = t
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        m += mass * j_lin.T @ j_lin + j_ang.T @ rotation @ tensor @ rotation.T @ j_ang
    return m


def hand_gravity(q):
    """G = dV/dq with V = sum_i m_i g z_i: G_j = sum_i m_i g (Jv_i)_{z, j}."""
    return sum(mass * GRAVITY * j_lin[2] for (_, _, j_lin, _), mass
               in zip(com_jacobians(q), MASSES))


def random_states(arm, seed, n=N_STATES):
    """Seeded (q, qdot, tau) within the URDF's position, speed and effort limits."""
    rng = np.random.default_rng(seed)
    lower, upper = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    speed = arm.model.velocityLimit
    return [(rng.uniform(lower, upper), rng.uniform(-speed, speed),
             rng.uniform(-arm.effort_limits, arm.effort_limits)) for _ in range(n)]


def test_loads_with_six_joints_in_chain_order_and_the_makers_limits(ur5e):
    assert ur5e.joints == JOINTS
    np.testing.assert_array_equal(ur5e.effort_limits, EFFORT_LIMITS)
    np.testing.assert_allclose(ur5e.model.velocityLimit, [SPEED_LIMIT] * 6, rtol=0, atol=1e-15)
    two_pi = 2.0 * np.pi
    np.testing.assert_allclose(ur5e.model.upperPositionLimit,
                               [two_pi, two_pi, np.pi, two_pi, two_pi, two_pi], atol=1e-15)
    np.testing.assert_allclose(ur5e.model.lowerPositionLimit,
                               -ur5e.model.upperPositionLimit, atol=1e-15)
    np.testing.assert_array_equal(ur5e.model.gravity.linear, [0.0, 0.0, -GRAVITY])


def test_total_mass_is_the_sum_of_the_published_link_masses(ur5e):
    import pinocchio
    # 3.761 + 8.058 + 2.846 + 1.37 + 1.3 + 0.365 kg; the fixed base carries none
    assert pinocchio.computeTotalMass(ur5e.model) == pytest.approx(17.7, abs=1e-12)
    assert MASSES.sum() == pytest.approx(17.7, abs=1e-12)


def test_flange_pose_equals_the_dh_chain(ur5e):
    import pinocchio
    frame_id = ur5e.model.getFrameId('flange')
    for q, _, _ in random_states(ur5e, seed=1, n=50):
        pinocchio.framesForwardKinematics(ur5e.model, ur5e.data, ur5e.configuration(q))
        np.testing.assert_allclose(ur5e.data.oMf[frame_id].homogeneous, dh_frames(q)[6],
                                   rtol=0, atol=1e-12)


def test_mass_matrix_is_symmetric_positive_definite_and_equals_the_hand_one(ur5e):
    smallest = np.inf
    for q, _, _ in random_states(ur5e, seed=2):
        m = ur5e.mass_matrix(q)
        assert np.array_equal(m, m.T)
        smallest = min(smallest, np.linalg.eigvalsh(m).min())
        np.testing.assert_allclose(m, hand_inertia(q), rtol=0, atol=1e-12)
    assert smallest > 0.0


def test_mdot_minus_2c_is_skew_symmetric(ur5e):
    # Central difference along qdot: error <= eps |M| / h (rounding) + h^2 |M'''| / 6
    # (truncation).  M's entries are trigonometric of frequency <= 2 in each angle, so
    # |M'''| <= |M| (2 |qdot|_1)^3.  h = 1e-6 balances the two at about 1e-9; allow 10x.
    step = 1e-6
    for q, qdot, _ in random_states(ur5e, seed=3):
        m_plus, m_minus = ur5e.inertia(q + step * qdot), ur5e.inertia(q - step * qdot)
        mdot = (m_plus - m_minus) / (2.0 * step)
        size = max(np.abs(m_plus).max(), np.abs(m_minus).max())
        tolerance = 10.0 * (np.finfo(float).eps * size / step
                            + step ** 2 * size * (2.0 * np.abs(qdot).sum()) ** 3 / 6.0)
        n = mdot - 2.0 * ur5e.coriolis_matrix(q, qdot)
        assert np.abs(n + n.T).max() <= tolerance
        # the check can fail: with C instead of 2C, N + N^T = Mdot, far above the tolerance
        assert np.abs(mdot).max() > 1e3 * tolerance


def test_aba_equals_m_inverse_of_tau_minus_c_qdot_minus_g(ur5e):
    for q, qdot, tau in random_states(ur5e, seed=4):
        expected = np.linalg.solve(ur5e.inertia(q),
                                   tau - ur5e.coriolis(q, qdot) @ qdot - ur5e.gravity(q))
        qddot = ur5e.forward_dynamics(q, qdot, tau)
        np.testing.assert_allclose(qddot, expected, rtol=1e-9, atol=1e-9)


def test_gravity_at_zero_equals_the_hand_dh_computation(ur5e):
    zero = np.zeros(6)
    np.testing.assert_allclose(ur5e.gravity(zero), hand_gravity(zero), rtol=0, atol=1e-10)
    # q = 0 by lever arms: the arm lies along -x of the base, the wrist COMs sit over
    # the wrist 1 axis at x = a2 + a3, all three pitch axes are horizontal (-y of the
    # base), joints 1 and 5 are vertical and the wrist 3 COM is on its own axis.
    wrist_masses = MASSES[3:].sum()
    shoulder = (MASSES[1] * 0.2125 + MASSES[2] * (0.425 + 0.2422)
                + wrist_masses * (0.425 + 0.3922))
    elbow = MASSES[2] * 0.2422 + wrist_masses * 0.3922
    expected = np.array([0.0, -shoulder, -elbow, 0.0, 0.0, 0.0]) * GRAVITY  # -59.76, -18.44
    np.testing.assert_allclose(ur5e.gravity(zero), expected, rtol=0, atol=1e-10)


def test_gravity_on_random_states_equals_the_hand_dh_computation(ur5e):
    for q, _, _ in random_states(ur5e, seed=5, n=50):
        np.testing.assert_allclose(ur5e.gravity(q), hand_gravity(q), rtol=0, atol=1e-10)
