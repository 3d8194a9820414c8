"""
Composite nonlinear feedback (CNF) pieces of Eq. (2) and Section 2, as pure functions.

Sign convention throughout: e = q - q_d, x = [e; edot] (e stacked over joints first),
and the error system  xdot = A x + B w  with  A = [[0, I], [-kp, -kv]],  B = [0; I].
"""

import numpy as np


def cnf_gains(alpha, n_joints=2):
    """
    Return (kp, kv) = (alpha^2 I, 2 alpha I), Section 1 below Eq. (2).

    This places both closed-loop poles of each joint's error at s = -alpha.
    """
    if not alpha > 0.0:
        raise ValueError(f'alpha must be > 0, got {alpha!r}')
    eye = np.eye(n_joints)
    return alpha * alpha * eye, 2.0 * alpha * eye


def error_system_matrix(kp, kv):
    """Return A = [[0, I], [-kp, -kv]], the linear part of Eq. (7)."""
    n = kp.shape[0]
    return np.block([[np.zeros((n, n)), np.eye(n)], [-kp, -kv]])


def lyapunov_p(a, q):
    """
    Solve the Lyapunov equation of Section 2,  A^T P + P A = -Q,  for P.

    Raises ValueError if A is not Hurwitz, Q is not symmetric positive definite, or
    the solution fails its own checks (residual, symmetry, positive definiteness).
    """
    a = np.asarray(a, dtype=float)
    q = np.asarray(q, dtype=float)
    if not np.allclose(q, q.T) or np.linalg.eigvalsh(q).min() <= 0.0:
        raise ValueError('Q must be symmetric positive definite')
    if np.linalg.eigvals(a).real.max() >= 0.0:
        raise ValueError('A must be Hurwitz for the Lyapunov equation to have a P > 0')
    # imported here, not at module level: cnf_fuzzy_sim's start-up stays light (scipy
    # costs about 0.2 s to import and only this function needs it)
    from scipy import linalg
    # scipy solves A X + X A^H = Q; with A -> A^T and Q -> -Q that is Section 2's equation
    p = linalg.solve_continuous_lyapunov(a.T, -q)
    p = 0.5 * (p + p.T)
    residual = lyapunov_residual(a, p, q)
    if residual > 1e-9 * max(1.0, np.abs(q).max()):
        raise ValueError(f'Lyapunov solve inaccurate: residual {residual:.3g}')
    if np.linalg.eigvalsh(p).min() <= 0.0:
        raise ValueError('Lyapunov solution is not positive definite')
    return p


def lyapunov_residual(a, p, q):
    """Max-abs residual of A^T P + P A + Q (zero when P solves the Section 2 equation)."""
    return float(np.abs(a.T @ p + p @ a + q).max())


def nonlinear_gain(edot, amplitude, decay):
    """
    CNF nonlinear gain of Section 3.1:  rho_i = amplitude_i exp(-decay_i |edot_i|) >= 0.

    It enters Eq. (2) as  - rho(edot) B^T P x, i.e. extra damping near the target that
    fades as the error rate grows.  (The paper writes rho(e); its formula uses edot.)
    """
    edot = np.asarray(edot, dtype=float)
    return np.asarray(amplitude, dtype=float) * np.exp(-np.asarray(decay, dtype=float)
                                                       * np.abs(edot))


def saturate(u, limit):
    """sat(u) = sign(u) min(limit, |u|), per channel (Eq. (2), both sat and sat_h)."""
    u = np.asarray(u, dtype=float)
    return np.sign(u) * np.minimum(np.asarray(limit, dtype=float), np.abs(u))


def clip(value, limit):
    """Scalar sat: sign(value) min(limit, |value|); returns (clipped, was_active)."""
    if value > limit:
        return limit, True
    if value < -limit:
        return -limit, True
    return value, False


# --- n joints (issue "Any arm from its URDF", item 2) -----------------------------------
# Ordering as above: x = [e_1..e_n, edot_1..edot_n]; joint i's own error is (x_i, x_{n+i}).


def broadcast_per_joint(value, n_joints, name):
    """
    Return ``value`` as a float array of ``n_joints`` entries (one per joint).

    A scalar (or a one-element list) is broadcast to every joint; an n-entry sequence is
    taken as is.  Any other length raises ValueError naming ``name`` and the rule, e.g.
    ``control.rho_amplitude: 2 entries given for 6 joints (give one value for all joints
    or one per joint)``.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name}: expected a number or one number per joint, '
                         f'got {value!r}') from None
    if arr.ndim == 0 or arr.shape == (1,):
        return np.full(n_joints, float(arr.ravel()[0]))
    if arr.ndim != 1 or arr.size != n_joints:
        given = f'{arr.size} entries' if arr.ndim == 1 else f'an array of shape {arr.shape}'
        raise ValueError(f'{name}: {given} given for {n_joints} joints '
                         '(give one value for all joints or one per joint)')
    return arr.copy()


def cnf_gains_per_joint(alpha, n_joints):
    """
    Return (kp, kv) = (diag(alpha_i^2), diag(2 alpha_i)), Section 1 below Eq. (2), per joint.

    ``alpha`` is a scalar (every joint) or one value per joint; each joint's error poles
    are both at s = -alpha_i.  For a scalar alpha and n = 2 this equals :func:`cnf_gains`.
    """
    a = broadcast_per_joint(alpha, n_joints, 'control.alpha')
    if not np.all(a > 0.0):
        raise ValueError(f'control.alpha: every entry must be > 0, got {a.tolist()}')
    return np.diag(a * a), np.diag(2.0 * a)


def error_system(kp, kv):
    """
    Return (A, B) of the error system of Eq. (7) for n joints:  xdot = A x + B w.

    A = [[0, I], [-kp, -kv]], B = [0; I] (2n x n).  ``kp``, ``kv`` are n x n matrices
    or n-vectors (then the diagonal gains of each joint).
    """
    kp, kv = _as_gain_matrix(kp), _as_gain_matrix(kv)
    n = kp.shape[0]
    if kv.shape != (n, n):
        raise ValueError(f'kv must be {n} x {n} like kp, got shape {kv.shape}')
    return error_system_matrix(kp, kv), np.vstack([np.zeros((n, n)), np.eye(n)])


def _as_gain_matrix(k, n_joints=None):
    k = np.asarray(k, dtype=float)
    if k.ndim == 0 and n_joints is not None:
        return float(k) * np.eye(n_joints)
    return np.diag(k) if k.ndim == 1 else k


def joint_index(i, n_joints):
    """Return the indices (e_i, edot_i) of joint i in x = [e; edot] (the order of Eq. (7))."""
    return np.array([i, n_joints + i])


def lyapunov_p_full(kp, kv, q):
    """
    P of Section 2 for the full 2n-state error system:  A^T P + P A = -Q,  A of Eq. (7).

    ``q`` is 2n x 2n in the order x = [e; edot].  Checks as :func:`lyapunov_p`
    (Q > 0, A Hurwitz, residual, P > 0); a failure is a ValueError naming
    control.lyapunov_q.
    """
    a, _ = error_system(kp, kv)
    q = np.asarray(q, dtype=float)
    if q.shape != a.shape:
        raise ValueError(f'control.lyapunov_q: Q must be {a.shape[0]} x {a.shape[0]} for '
                         f'{a.shape[0] // 2} joints, got shape {q.shape}')
    try:
        return lyapunov_p(a, q)
    except ValueError as exc:
        raise ValueError(f'control.lyapunov_q: {exc}') from None


def lyapunov_p_per_joint(kp, kv, q):
    """
    P of Section 2 solved per joint: each joint's 2x2 block, A_i^T P_i + P_i A_i = -Q_i.

    A_i = [[0, 1], [-kp_i, -kv_i]] is joint i's error system (Eq. (7) with diagonal
    gains).  ``q`` is either 2n x 2n in the order x = [e; edot] with no entries coupling
    different joints, or an array of n 2x2 blocks Q_i on (e_i, edot_i).  Each block is
    solved and checked by :func:`lyapunov_p` (Q_i > 0, A_i Hurwitz, residual, P_i > 0);
    the assembled 2n x 2n P (same order as x) is checked against the full equation.
    Equals :func:`lyapunov_p_full` whenever Q has no cross-joint entries.
    """
    kp, kv = _as_gain_matrix(kp), _as_gain_matrix(kv)
    n = kp.shape[0]
    if np.any(kp != np.diag(np.diag(kp))) or np.any(kv != np.diag(np.diag(kv))):
        raise ValueError('a per-joint P needs diagonal kp and kv; use lyapunov_p_full')
    blocks = _joint_blocks(np.asarray(q, dtype=float), n)
    p = np.zeros((2 * n, 2 * n))
    for i in range(n):
        a_i = np.array([[0.0, 1.0], [-kp[i, i], -kv[i, i]]])
        try:
            p_i = lyapunov_p(a_i, blocks[i])
        except ValueError as exc:
            raise ValueError(f'control.lyapunov_q, joint {i + 1}: {exc}') from None
        idx = joint_index(i, n)
        p[np.ix_(idx, idx)] = p_i
    a, _ = error_system(kp, kv)
    q_full = np.zeros_like(p)
    for i in range(n):
        idx = joint_index(i, n)
        q_full[np.ix_(idx, idx)] = blocks[i]
    residual = lyapunov_residual(a, p, q_full)
    if residual > 1e-9 * max(1.0, np.abs(q_full).max()):
        raise ValueError(f'per-joint Lyapunov solve inaccurate: residual {residual:.3g}')
    return p


def _joint_blocks(q, n):
    if q.shape == (n, 2, 2):
        return q
    if q.shape != (2 * n, 2 * n):
        raise ValueError(f'control.lyapunov_q: Q must be {2 * n} x {2 * n} or {n} blocks of '
                         f'2 x 2 for {n} joints, got shape {q.shape}')
    blocks = np.array([q[np.ix_(joint_index(i, n), joint_index(i, n))] for i in range(n)])
    rest = q.copy()
    for i in range(n):
        idx = joint_index(i, n)
        rest[np.ix_(idx, idx)] = 0.0
    if np.any(rest != 0.0):
        raise ValueError('control.lyapunov_q: a per-joint P needs Q without entries coupling '
                         'different joints; solve the full 2n system instead')
    return blocks


def commanded_acceleration(e, edot, qddot_ref, kp, kv, v, rho_amplitude, rho_decay,
                           accel_limit, cnf_terms=True):
    """
    Acceleration command of Eq. (2) / Eq. (5) for n joints, before the fuzzy term.

        cnf_terms:  u = sat_h(qddot_d - kv edot - kp e - rho(edot) v)   (Eq. (2), E13)
        otherwise:  u = qddot_d - kv edot - kp e                        (af, errata E10)

    with e = q - q_d, v = B^T P x and rho_i = a_i exp(-b_i |edot_i|).  ``kp``, ``kv`` are
    n x n, per-joint vectors or scalars; rho and h per joint or scalars.  Returns
    (u, saturated per joint).
    """
    e, edot = np.asarray(e, dtype=float), np.asarray(edot, dtype=float)
    kp, kv = _as_gain_matrix(kp, e.size), _as_gain_matrix(kv, e.size)
    u = np.asarray(qddot_ref, dtype=float) - kv @ edot - kp @ e
    if not cnf_terms:
        return u, np.zeros(u.shape, dtype=bool)
    u = u - nonlinear_gain(edot, rho_amplitude, rho_decay) * np.asarray(v, dtype=float)
    h = np.asarray(accel_limit, dtype=float)
    return saturate(u, h), np.abs(u) > h


def joint_torque(inertia, bias, u, fhat, torque_limit):
    """
    Outer part of Eq. (2) / Eq. (5):  tau = sat[M(q) (u - fhat) + C(q, qdot) qdot + G(q)].

    ``bias`` = C qdot + G; ``fhat`` = 0 for ``cnf``.  Returns (tau, saturated per joint).
    """
    tau = np.asarray(inertia, dtype=float) @ (np.asarray(u, dtype=float)
                                              - np.asarray(fhat, dtype=float))
    tau = tau + np.asarray(bias, dtype=float)
    limit = np.asarray(torque_limit, dtype=float)
    return saturate(tau, limit), np.abs(tau) > limit


def nominal_drive(inertia, bias, qdot, armature, viscous, coulomb):
    """
    Add the drive to the nominal model (issue 20, item 2; docs/drive_and_adaptation.md).

        M_n = M + diag(a)                         (a: model.armature, on M's diagonal)
        h_n = C qdot + G + b qdot + c sgn(qdot)   (b, c: model.viscous_friction, coulomb)

    The plant's friction opposes motion (errata E2), so the law adds + b qdot + c sgn(qdot)
    to cancel it; sgn(0) = 0.  ``inertia`` M (n x n) and ``bias`` C qdot + G of the rigid
    arm; returns (M_n, h_n).  The equation oracle's form; model/drive.py's DriveModel
    gets M_n from Pinocchio's crba with model.armature instead.
    """
    qdot = np.asarray(qdot, dtype=float)
    sign = np.where(qdot > 0.0, 1.0, np.where(qdot < 0.0, -1.0, 0.0))
    m = np.array(inertia, dtype=float)
    m[np.diag_indices_from(m)] += np.asarray(armature, dtype=float)
    return m, (np.asarray(bias, dtype=float) + np.asarray(viscous, dtype=float) * qdot
               + np.asarray(coulomb, dtype=float) * sign)


# --- set points (issue "CNF's own task") -----------------------------------------------

#: rho forms of ``control.rho_form``: the paper's rho(edot) (E13) and the CNF
#: literature's set-point rho(e) (docs/cnf_design.md).
RHO_FORMS = ('paper', 'set_point')


def set_point_gain(e, e_start, amplitude, decay):
    """
    Return the set-point nonlinear gain of the CNF literature, in our sign (rho_i >= 0).

        rho_i = beta_i exp(-alpha_i alpha0_i |e_i|),   alpha0_i = 1 / |e_i(0)|,

    with beta = ``amplitude``, alpha = ``decay`` (dimensionless) and e(0) = ``e_start``,
    the error to the target when the set point was taken.  The literature (Lin, Pachter &
    Banda 1998; Chen, Lee, Peng & Venkataramanan 2003) writes rho = -beta exp(...) <= 0
    in u = F x + rho B^T P x; our law subtracts rho v (Eq. (2)), so the sign flips.  rho is
    beta e^-alpha at the step and rises to beta at the target.  A joint with e(0) = 0 (no
    step) gets rho = beta.  docs/cnf_design.md, "rho for set points".
    """
    e = np.abs(np.asarray(e, dtype=float))
    start = np.abs(np.asarray(e_start, dtype=float))
    ratio = np.divide(e, start, out=np.zeros(np.broadcast(e, start).shape), where=start > 0.0)
    return np.asarray(amplitude, dtype=float) * np.exp(-np.asarray(decay, dtype=float) * ratio)
