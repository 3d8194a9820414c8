"""
The numpy oracle of one control tick: the paper's equations composed, for tests only.

:func:`equation_step` evaluates Eq. (2), (4), (5), (9) and (10) (and the drive and the
modifications of issue 20, item 4) from the array functions of cnf_law and fuzzy, as
printed, theta stepped by Eq. (D1) (fuzzy.leakage_step: the leakage of Eq. (10)
exactly); TrackingController.step runs the compiled kernel of
joint_space_kernels.py, and the tests hold one against the other.  The benchmark's
naive reference simulation uses it too.
"""

from cnf_fuzzy_ros.control import cnf_law, fuzzy
import numpy as np


def equation_step(ctrl, theta, q, qdot, q_ref, qdot_ref, qddot_ref, dt, memory=None):
    """
    Evaluate one tick of ``ctrl``'s law from the array functions of the equations.

    A readable composition of cnf_law and fuzzy (Eq. (2), (4), (5), (9), (10)) used as
    the oracle for TrackingController.step in tests and as the numpy baseline in the
    benchmark (ctrl is a TrackingController: its gains, model and settings).  ``theta``
    is theta-hat before the tick; returns (tau, theta after).
    The paper's rho only: the set-point rho needs e(0), a state of the controller.

    With a drive the nominal model is cnf_law.nominal_drive's (M + diag(a), h + b qdot +
    c sgn(qdot)).  With a modification of the adaptive law (issue 20, item 4) the law
    has a state besides theta: ``memory``, a dict the caller keeps from tick to tick
    (start with {}), updated in place: the last tick ('previous': qdot, tau, M_n, h_n),
    the filtered model error, the projection's box and gamma's factors per joint
    (fuzzy.model_error_sample, filter_model_error, dead_zone_step, project_box).
    """
    if ctrl.rho_form != 'paper':
        raise ValueError('equation_step: rho_form paper only (the set-point rho keeps e(0))')
    modified = ctrl.modified
    if modified and memory is None:
        raise ValueError('equation_step: a modified adaptive law needs memory (a dict)')
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    n = q.size
    e, edot = q - np.asarray(q_ref, float), qdot - np.asarray(qdot_ref, float)
    x = np.concatenate([e, edot])
    v = ctrl.p[n:] @ x                                             # B^T P x
    kp, kv = ctrl.kp_vec, ctrl.kv_vec
    u, _ = cnf_law.commanded_acceleration(e, edot, qddot_ref, kp, kv, v, ctrl.rho_a_vec,
                                          ctrl.rho_b_vec, ctrl.h_vec, ctrl.kind.cnf_terms)
    rigid = ctrl.rigid_model
    m = rigid.inertia(q)
    h = rigid.coriolis(q, qdot) @ qdot + rigid.gravity(q)
    if ctrl.model is not rigid:   # the drive: M + diag(a), h + b qdot + c sgn(qdot)
        m, h = cnf_law.nominal_drive(m, h, qdot, ctrl.drive['armature'],
                                     ctrl.drive['viscous_friction'],
                                     ctrl.drive['coulomb_friction'])
    theta_next = theta
    fhat = np.zeros(n)
    if ctrl.kind.adaptive_law is not None:
        structure = ctrl.fuzzy_structure
        if structure == 'paper':
            xi = fuzzy.fuzzy_basis(x, ctrl.fuzzy_centers, ctrl.fuzzy_width)
        else:
            xi = fuzzy.structure_basis(structure, x, ctrl.fuzzy_centers, ctrl.fuzzy_width)
        fhat = fuzzy.structure_output(structure, theta, xi)
        # Eq. (9)'s gamma xi v^T and Eq. (10)'s leakage rate, stepped by Eq. (D1)
        forcing = fuzzy.structure_rate(structure, 'gradient', xi, v, theta, 0.0, ctrl.gamma,
                                       0.0)
        leak_rate = np.zeros(n)
        if ctrl.kind.adaptive_law == 'leakage':
            leak_rate += ctrl.leak_sign * ctrl.leakage_k1 * ctrl.gamma * np.linalg.norm(x)
        if modified and memory.get('gamma_scale') is None:   # M_n,ii at the first tick
            memory['gamma_scale'] = (np.max(np.diag(m)) / np.diag(m) if ctrl.scaling_on
                                     else np.ones(n))
        if ctrl.scaling_on:     # gamma_i = gamma max_j M_jj / M_ii: Eq. (9) / (10) per joint
            forcing = forcing * memory['gamma_scale'][None, :]
            leak_rate = leak_rate * memory['gamma_scale']
        stepped = fuzzy.leakage_step(theta, forcing, leak_rate, dt)
        if ctrl.dead_zone_on:
            error = _equation_model_error(ctrl, memory, qdot, m, h, dt)
            adapting = np.abs(error) > ctrl.dead_zone_vec
            theta_next = fuzzy.dead_zone_step(theta, stepped, adapting, ctrl.relaxation_rate,
                                              dt)
        else:
            theta_next = stepped
        if ctrl.projection_on:
            if memory.get('bounds') is None:      # the box in rad/s^2: B_i / M_n,ii at the start
                torque = ctrl.projection_vec
                memory['bounds'] = np.where(torque > 0.0, torque / np.where(
                    torque > 0.0, np.diag(m), 1.0), np.inf)
            theta_next = fuzzy.project_box(theta_next, memory['bounds'])
    tau, _ = cnf_law.joint_torque(m, h, u, fhat, ctrl.torque_limit)
    if modified:
        memory['previous'] = (qdot, np.asarray(tau, dtype=float), m, h) if dt > 0.0 else None
    return tau, theta_next


def _equation_model_error(ctrl, memory, qdot, m, h, dt):
    """Return the filtered model error of equation_step's memory after this tick."""
    error = memory.get('model_error', np.zeros(qdot.size))
    if dt > 0.0:
        previous = memory.get('previous')
        if previous is None:              # no tick to compare with: no evidence
            error = np.zeros(qdot.size)
        else:
            qdot_previous, tau_previous, m_previous, h_previous = previous
            sample = fuzzy.model_error_sample(qdot, qdot_previous, dt, m, m_previous, h,
                                              h_previous, tau_previous)
            error = fuzzy.filter_model_error(error, sample, dt, ctrl.model_error_time_constant)
    memory['model_error'] = error
    return error
