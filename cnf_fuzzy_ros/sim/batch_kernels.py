"""
The paper arm's closed loop for many runs at once, compiled with Numba (``prange``).

One run is exactly what sim.simulation runs on the paper arm's fast path: the scalar
controller tick of ``TrackingController.step`` (Eq. (2) / (5), the fuzzy basis of
errata E7 as ``fuzzy.rule_weights_of_sum`` forms it, adaptive law 1, Eq. (9), or 2,
Eq. (10) with the sign of errata E4, the theta_max bound), the plant's torque clamp,
zero-order hold and ``plant.rk4_two_joints`` on ``plant._paper_arm_kernel``'s Eq. (1)
(M, C of errata E1, G of E9, F of E2 and E3), then ``ArmPlant.step``'s divergence
check.  Every operation is written in the order of those Python functions, so that
IEEE arithmetic (no fastmath, no reassociation) and libm's exp, sin and cos give the
same bits; the tests compare each run with simulate.  kp and kv are per joint: with
unequal gains the controller runs its n-joint path (control/joint_space_kernels.py's
control_law), whose fuzzy sums the kernel then forms in that order (``n_joint_order``).

Nothing per tick is stored but the controller's ||theta|| (the metrics need its value
at half the run, which a diverged run only knows at its end): the metrics of
evaluation.metrics.compute_metrics are accumulated as streaming sums (:data:`ACC_FIELDS`)
and finished by sim.batch_simulation.
"""

import math

from numba import njit, prange
import numpy as np

#: Per-run float parameters (columns of ``fparams``).
F_FIELDS = (
    'kp1', 'kp2', 'kv1', 'kv2', 'p0', 'p1', 'p2', 'p3', 'p4', 'p5', 'p6', 'p7',
    'rho_a1', 'rho_a2', 'rho_b1', 'rho_b2', 'h1', 'h2', 'lim1', 'lim2',
    'gamma', 'leakage_k1', 'leak_sign', 'theta_max',
    'ctrl_a1', 'ctrl_a2', 'ctrl_a3', 'ctrl_g1', 'ctrl_g2',
    'plant_a1', 'plant_a2', 'plant_a3', 'plant_g1', 'plant_g2',
    'f_sign', 'f_b1', 'f_b2', 'f_f1', 'f_f2', 'f_d1', 'f_d2', 'f_w',
    'plant_lim1', 'plant_lim2', 'div_position', 'div_velocity',
    'q1_0', 'q2_0', 'w1_0', 'w2_0',
    'metric_lim1', 'metric_lim2', 'error_window_start', 'settling_band',
    'slope0', 'slope1', 'slope2', 'slope3', 'slope4',
    'offset0', 'offset1', 'offset2', 'offset3', 'offset4',
    'th1_0', 'th1_1', 'th1_2', 'th1_3', 'th1_4',
    'th2_0', 'th2_1', 'th2_2', 'th2_3', 'th2_4',
)
#: Per-run integer parameters (columns of ``iparams``).
I_FIELDS = ('cnf_terms', 'law', 'ctrl_g1_on_q1', 'ctrl_c21_printed', 'plant_g1_on_q1',
            'plant_c21_printed', 'coulomb_joint1', 'substeps', 'noise_index',
            'reference_index', 'n_joint_order')
F = {name: i for i, name in enumerate(F_FIELDS)}
I = {name: i for i, name in enumerate(I_FIELDS)}   # noqa: E741
#: Per-joint accumulators (``acc[run, joint, k]``).
ACC_FIELDS = ('sum_e2', 'iae', 'max_late', 'sum_e2_late', 'overshoot', 'crossed',
              'last_outside', 'tv', 'limit_count', 'accel_count', 'sum_comp2')
A = {name: i for i, name in enumerate(ACC_FIELDS)}
#: adaptive_law codes of ``iparams[:, I['law']]``
LAW_NONE, LAW_GRADIENT, LAW_LEAKAGE = 0, 1, 2
#: run status codes
OK, DIVERGED_POSITION, DIVERGED_VELOCITY, NOT_FINITE_TORQUE = 0, 1, 2, 3

# column indices as module constants: Numba freezes globals at compile time
(KP1, KV1, P0, RA1, RA2, RB1, RB2, H1, H2, LIM1, LIM2, GAMMA, K1, LEAK, TMAX, CA1, PA1, FS,
 PL1, PL2, PMAX, VMAX, Q10, ML1, EWS, BAND, SL0, OF0, TH10, TH20) = (
    F['kp1'], F['kv1'], F['p0'], F['rho_a1'], F['rho_a2'], F['rho_b1'], F['rho_b2'], F['h1'],
    F['h2'], F['lim1'], F['lim2'], F['gamma'], F['leakage_k1'], F['leak_sign'],
    F['theta_max'], F['ctrl_a1'], F['plant_a1'], F['f_sign'], F['plant_lim1'],
    F['plant_lim2'], F['div_position'], F['div_velocity'], F['q1_0'], F['metric_lim1'],
    F['error_window_start'], F['settling_band'], F['slope0'], F['offset0'], F['th1_0'],
    F['th2_0'])
(ICNF, ILAW, ICG1, ICC21, IPG1, IPC21, IJ1, ISUB, INOISE, IREF, IORDER) = range(len(I_FIELDS))
(SUM_E2, IAE, MAX_LATE, SUM_E2_LATE, OVERSHOOT, CROSSED, LAST_OUTSIDE, TV, LIMIT_COUNT,
 ACCEL_COUNT, SUM_COMP2) = range(len(ACC_FIELDS))


@njit(cache=True)
def _acceleration(t, q1, q2, qd1, qd2, tau1, tau2, a1, a2, a3, g1c, g2c, g1_on_q1,
                  c21_printed, sign, b1, b2, f1c, f2c, d1, d2, w, joint1_sgn):
    # plant._paper_arm_kernel's acc, operation for operation
    c2 = math.cos(q2)
    s = a3 * math.sin(q2)
    c12 = g2c * math.cos(q1 + q2)
    m12 = a2 + a3 * c2
    m11 = a1 + 2.0 * a3 * c2
    gq = math.cos(q1) if g1_on_q1 else c2
    h1 = -s * qd2 * (2.0 * qd1 + qd2) + g1c * gq + c12
    h2 = s * (qd2 if c21_printed else qd1) * qd1 + c12
    v2 = qd1 if joint1_sgn else qd2
    swt = math.sin(w * t)
    sg1 = float(int(qd1 > 0.0) - int(qd1 < 0.0))
    sg2 = float(int(v2 > 0.0) - int(v2 < 0.0))
    r1 = tau1 + sign * (b1 * qd1 + f1c * sg1) + d1 * swt - h1
    r2 = tau2 + sign * (b2 * qd2 + f2c * sg2) + d2 * swt - h2
    inv_det = 1.0 / (m11 * a2 - m12 * m12)
    return (a2 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det


@njit(cache=True)
def _run(fp, ip, times, dt, period_ns, refs, noise, acc, theta_series, logged):
    """Run one closed loop; returns (status, rows logged, plant time_ns at the end)."""
    ticks = times.shape[0]
    kp1, kp2, kv1, kv2 = fp[KP1], fp[KP1 + 1], fp[KV1], fp[KV1 + 1]
    p0, p1, p2, p3 = fp[P0], fp[P0 + 1], fp[P0 + 2], fp[P0 + 3]
    p4, p5, p6, p7 = fp[P0 + 4], fp[P0 + 5], fp[P0 + 6], fp[P0 + 7]
    ra1, ra2, rb1, rb2, hl1, hl2 = fp[RA1], fp[RA2], fp[RB1], fp[RB2], fp[H1], fp[H2]
    lim1, lim2 = fp[LIM1], fp[LIM2]
    gamma, k1, leak_sign, tm = fp[GAMMA], fp[K1], fp[LEAK], fp[TMAX]
    ca1, ca2, ca3, cg1, cg2 = fp[CA1], fp[CA1 + 1], fp[CA1 + 2], fp[CA1 + 3], fp[CA1 + 4]
    pa1, pa2, pa3, pg1, pg2 = fp[PA1], fp[PA1 + 1], fp[PA1 + 2], fp[PA1 + 3], fp[PA1 + 4]
    fsign, fb1, fb2, ff1, ff2 = fp[FS], fp[FS + 1], fp[FS + 2], fp[FS + 3], fp[FS + 4]
    fd1, fd2, fw = fp[FS + 5], fp[FS + 6], fp[FS + 7]
    pl1, pl2, pmax, vmax = fp[PL1], fp[PL2], fp[PMAX], fp[VMAX]
    ml1, ml2, ews, band = fp[ML1], fp[ML1 + 1], fp[EWS], fp[BAND]
    sl0, sl1, sl2, sl3, sl4 = fp[SL0], fp[SL0 + 1], fp[SL0 + 2], fp[SL0 + 3], fp[SL0 + 4]
    of0, of1, of2, of3, of4 = fp[OF0], fp[OF0 + 1], fp[OF0 + 2], fp[OF0 + 3], fp[OF0 + 4]
    t0, t1, t2, t3, t4 = fp[TH10], fp[TH10 + 1], fp[TH10 + 2], fp[TH10 + 3], fp[TH10 + 4]
    z0, z1, z2, z3, z4 = fp[TH20], fp[TH20 + 1], fp[TH20 + 2], fp[TH20 + 3], fp[TH20 + 4]
    cnf_terms, law = ip[ICNF] != 0, ip[ILAW]
    cg1_on_q1, cc21, pg1_on_q1, pc21, joint1 = (ip[ICG1] != 0, ip[ICC21] != 0,
                                                ip[IPG1] != 0, ip[IPC21] != 0, ip[IJ1] != 0)
    substeps = ip[ISUB]
    noise_index, ref_index = ip[INOISE], ip[IREF]
    n_joint_order = ip[IORDER] != 0
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    q1, q2, w1, w2 = fp[Q10], fp[Q10 + 1], fp[Q10 + 2], fp[Q10 + 3]
    time_ns = 0
    limit_level1 = ml1 * (1.0 - 1e-12)
    limit_level2 = ml2 * (1.0 - 1e-12)
    # per-joint overshoot state: side of the first |e| > 1e-12, and before it the
    # largest excursion to either side after the first sample on that side
    side = np.zeros(2)
    neg_tail = np.full(2, -np.inf)
    pos_tail = np.full(2, -np.inf)
    neg_seen = np.zeros(2)
    pos_seen = np.zeros(2)
    prev_tau1 = prev_tau2 = 0.0
    prev_abs_e1 = prev_abs_e2 = 0.0
    comp1 = comp2 = 0.0
    status = 0
    rows = 0
    for k in range(ticks):
        tk = times[k]
        qr1, qr2 = refs[ref_index, k, 0], refs[ref_index, k, 1]
        qdr1, qdr2 = refs[ref_index, k, 2], refs[ref_index, k, 3]
        qddr1, qddr2 = refs[ref_index, k, 4], refs[ref_index, k, 5]
        if noise_index >= 0:
            mq1 = q1 + noise[noise_index, k, 0]
            mq2 = q2 + noise[noise_index, k, 1]
            mw1 = w1 + noise[noise_index, k, 2]
            mw2 = w2 + noise[noise_index, k, 3]
        else:
            mq1, mq2, mw1, mw2 = q1, q2, w1, w2
        # --- TrackingController.step (the scalar fast path) ---
        e1 = mq1 - qr1
        e2 = mq2 - qr2
        ed1 = mw1 - qdr1
        ed2 = mw2 - qdr2
        v1 = p0 * e1 + p1 * e2 + p2 * ed1 + p3 * ed2
        v2 = p4 * e1 + p5 * e2 + p6 * ed1 + p7 * ed2
        u1 = qddr1 - kv1 * ed1 - kp1 * e1
        u2 = qddr2 - kv2 * ed2 - kp2 * e2
        sat1 = sat2 = False
        if cnf_terms:
            r1 = ra1 * math.exp(-rb1 * abs(ed1))
            r2 = ra2 * math.exp(-rb2 * abs(ed2))
            u1 -= r1 * v1
            u2 -= r2 * v2
            if u1 > hl1:
                u1, sat1 = hl1, True
            elif u1 < -hl1:
                u1, sat1 = -hl1, True
            if u2 > hl2:
                u2, sat2 = hl2, True
            elif u2 < -hl2:
                u2, sat2 = -hl2, True
        f1 = f2 = 0.0
        if law != LAW_NONE:
            s1 = e1 + e2 + ed1 + ed2
            l0, l1, l2, l3, l4 = (sl0 * s1 - of0, sl1 * s1 - of1, sl2 * s1 - of2,
                                  sl3 * s1 - of3, sl4 * s1 - of4)
            top = l0        # Python's max(): the first of equal values
            if l1 > top:
                top = l1
            if l2 > top:
                top = l2
            if l3 > top:
                top = l3
            if l4 > top:
                top = l4
            w0 = math.exp(l0 - top)
            wa = math.exp(l1 - top)
            wb = math.exp(l2 - top)
            wc = math.exp(l3 - top)
            wd = math.exp(l4 - top)
            total = w0 + wa + wb + wc + wd
            keep = 1.0
            if law == LAW_LEAKAGE:
                keep += leak_sign * dt * k1 * gamma * math.sqrt(
                    e1 * e1 + e2 * e2 + ed1 * ed1 + ed2 * ed2)
            if n_joint_order:
                # joint_space_kernels.control_law's order: xi = w / total, then theta^T xi
                w0, wa, wb, wc, wd = w0 / total, wa / total, wb / total, wc / total, wd / total
                f1 = t0 * w0 + t1 * wa + t2 * wb + t3 * wc + t4 * wd
                f2 = z0 * w0 + z1 * wa + z2 * wb + z3 * wc + z4 * wd
                g = gamma * dt
                x0, x1, x2, x3, x4 = g * w0, g * wa, g * wb, g * wc, g * wd
                t0, t1, t2, t3, t4 = (keep * t0 + x0 * v1, keep * t1 + x1 * v1,
                                      keep * t2 + x2 * v1, keep * t3 + x3 * v1,
                                      keep * t4 + x4 * v1)
                z0, z1, z2, z3, z4 = (keep * z0 + x0 * v2, keep * z1 + x1 * v2,
                                      keep * z2 + x2 * v2, keep * z3 + x3 * v2,
                                      keep * z4 + x4 * v2)
            else:
                inv = 1.0 / total
                f1 = (t0 * w0 + t1 * wa + t2 * wb + t3 * wc + t4 * wd) * inv
                f2 = (z0 * w0 + z1 * wa + z2 * wb + z3 * wc + z4 * wd) * inv
                g = gamma * dt * inv
                gv1, gv2 = g * v1, g * v2
                t0, t1, t2, t3, t4 = (keep * t0 + gv1 * w0, keep * t1 + gv1 * wa,
                                      keep * t2 + gv1 * wb, keep * t3 + gv1 * wc,
                                      keep * t4 + gv1 * wd)
                z0, z1, z2, z3, z4 = (keep * z0 + gv2 * w0, keep * z1 + gv2 * wa,
                                      keep * z2 + gv2 * wb, keep * z3 + gv2 * wc,
                                      keep * z4 + gv2 * wd)
            u1 -= f1
            u2 -= f2
            hi = max(max(max(t0, t1), max(t2, t3)), t4)
            lo = min(min(min(t0, t1), min(t2, t3)), t4)
            hi2 = max(max(max(z0, z1), max(z2, z3)), z4)
            lo2 = min(min(min(z0, z1), min(z2, z3)), z4)
            if hi > tm or lo < -tm or hi2 > tm or lo2 < -tm:
                t0 = min(tm, max(-tm, t0)) if t0 == t0 else 0.0
                t1 = min(tm, max(-tm, t1)) if t1 == t1 else 0.0
                t2 = min(tm, max(-tm, t2)) if t2 == t2 else 0.0
                t3 = min(tm, max(-tm, t3)) if t3 == t3 else 0.0
                t4 = min(tm, max(-tm, t4)) if t4 == t4 else 0.0
                z0 = min(tm, max(-tm, z0)) if z0 == z0 else 0.0
                z1 = min(tm, max(-tm, z1)) if z1 == z1 else 0.0
                z2 = min(tm, max(-tm, z2)) if z2 == z2 else 0.0
                z3 = min(tm, max(-tm, z3)) if z3 == z3 else 0.0
                z4 = min(tm, max(-tm, z4)) if z4 == z4 else 0.0
        # TwoLinkArm.terms of the controller's nominal model, at the measured state
        c2 = math.cos(mq2)
        s = ca3 * math.sin(mq2)
        c12 = cg2 * math.cos(mq1 + mq2)
        a3c2 = ca3 * c2
        m12 = ca2 + a3c2
        gt1 = cg1 * (math.cos(mq1) if cg1_on_q1 else c2) + c12
        c21_rate = mw2 if cc21 else mw1
        bias1 = -s * mw2 * mw1 - s * (mw1 + mw2) * mw2 + gt1
        bias2 = s * c21_rate * mw1 + c12
        m11 = ca1 + 2.0 * a3c2
        m22 = ca2
        if law != LAW_NONE:
            comp1, comp2 = m11 * f1 + m12 * f2, m12 * f1 + m22 * f2
        tau1 = m11 * u1 + m12 * u2 + bias1
        tau2 = m12 * u1 + m22 * u2 + bias2
        if tau1 > lim1:           # (the torque_saturated flags enter no metric)
            tau1 = lim1
        elif tau1 < -lim1:
            tau1 = -lim1
        if tau2 > lim2:
            tau2 = lim2
        elif tau2 < -lim2:
            tau2 = -lim2
        if tau1 != tau1 or tau2 != tau2:
            status = NOT_FINITE_TORQUE
            break
        theta_norm = 0.0
        if law != LAW_NONE and n_joint_order:    # rule by rule, joint by joint
            theta_norm = math.sqrt(t0 * t0 + z0 * z0 + t1 * t1 + z1 * z1 + t2 * t2
                                   + z2 * z2 + t3 * t3 + z3 * z3 + t4 * t4 + z4 * z4)
        elif law != LAW_NONE:
            theta_norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + t3 * t3 + t4 * t4
                                   + z0 * z0 + z1 * z1 + z2 * z2 + z3 * z3 + z4 * z4)
        # --- the logged row: metrics accumulated (evaluation.metrics.compute_metrics) ---
        theta_series[k] = theta_norm
        rows = k + 1
        logged[0], logged[1], logged[2], logged[3] = q1, q2, w1, w2
        ea1 = q1 - qr1
        ea2 = q2 - qr2
        swt = math.sin(fw * tk)
        for j in range(2):
            e = ea1 if j == 0 else ea2
            tau = tau1 if j == 0 else tau2
            abs_e = abs(e)
            acc[j, SUM_E2] += e * e
            if k > 0:
                acc[j, IAE] += (prev_abs_e1 if j == 0 else prev_abs_e2) * (tk - times[k - 1])
                acc[j, TV] += abs(tau - (prev_tau1 if j == 0 else prev_tau2))
            if tk >= ews:
                acc[j, MAX_LATE] = max(acc[j, MAX_LATE], abs_e)
                acc[j, SUM_E2_LATE] += e * e
            elif side[j] == 0.0:
                if abs_e > 1e-12:
                    side[j] = 1.0 if e > 0.0 else -1.0
                    tail = neg_tail[j] if side[j] > 0.0 else pos_tail[j]
                    seen = neg_seen[j] if side[j] > 0.0 else pos_seen[j]
                    if seen > 0.0:
                        acc[j, CROSSED] = 1.0
                        acc[j, OVERSHOOT] = max(tail, -side[j] * e)
                else:
                    if e < 0.0:
                        neg_seen[j] = 1.0
                    if neg_seen[j] > 0.0:
                        neg_tail[j] = max(neg_tail[j], -e)
                    if e > 0.0:
                        pos_seen[j] = 1.0
                    if pos_seen[j] > 0.0:
                        pos_tail[j] = max(pos_tail[j], e)
            else:
                if acc[j, CROSSED] == 0.0 and side[j] * e < 0.0:
                    acc[j, CROSSED] = 1.0
                    acc[j, OVERSHOOT] = -side[j] * e
                elif acc[j, CROSSED] > 0.0:
                    acc[j, OVERSHOOT] = max(acc[j, OVERSHOOT], -side[j] * e)
            if abs_e > band:
                acc[j, LAST_OUTSIDE] = k
            if abs(tau) >= (limit_level1 if j == 0 else limit_level2):
                acc[j, LIMIT_COUNT] += 1.0
            if (sat1 if j == 0 else sat2):
                acc[j, ACCEL_COUNT] += 1.0
            rate = w1 if j == 0 else (w1 if joint1 else w2)
            sgn = 1.0 if rate > 0.0 else (-1.0 if rate < 0.0 else 0.0)
            if j == 0:
                true_f = fsign * (fb1 * w1 + ff1 * sgn) + fd1 * swt
                comp_error = true_f - comp1
            else:
                true_f = fsign * (fb2 * w2 + ff2 * sgn) + fd2 * swt
                comp_error = true_f - comp2
            acc[j, SUM_COMP2] += comp_error * comp_error
        prev_tau1, prev_tau2 = tau1, tau2
        prev_abs_e1, prev_abs_e2 = abs(ea1), abs(ea2)
        # --- ArmPlant.step: clamp, zero-order hold, rk4_two_joints, divergence ---
        tau1 = 0.0 if not -np.inf < tau1 < np.inf else (
            pl1 if tau1 > pl1 else -pl1 if tau1 < -pl1 else tau1)
        tau2 = 0.0 if not -np.inf < tau2 < np.inf else (
            pl2 if tau2 > pl2 else -pl2 if tau2 < -pl2 else tau2)
        start = time_ns / 1e9
        for i in range(substeps):
            t = start + i * h
            th = t + hh
            a1, a2 = _acceleration(t, q1, q2, w1, w2, tau1, tau2, pa1, pa2, pa3, pg1, pg2,
                                   pg1_on_q1, pc21, fsign, fb1, fb2, ff1, ff2, fd1, fd2, fw,
                                   joint1)
            k2q1, k2q2 = w1 + hh * a1, w2 + hh * a2
            b1, b2 = _acceleration(th, q1 + hh * w1, q2 + hh * w2, k2q1, k2q2, tau1, tau2,
                                   pa1, pa2, pa3, pg1, pg2, pg1_on_q1, pc21, fsign, fb1, fb2,
                                   ff1, ff2, fd1, fd2, fw, joint1)
            k3q1, k3q2 = w1 + hh * b1, w2 + hh * b2
            c1, c2 = _acceleration(th, q1 + hh * k2q1, q2 + hh * k2q2, k3q1, k3q2, tau1,
                                   tau2, pa1, pa2, pa3, pg1, pg2, pg1_on_q1, pc21, fsign,
                                   fb1, fb2, ff1, ff2, fd1, fd2, fw, joint1)
            k4q1, k4q2 = w1 + h * c1, w2 + h * c2
            d1, d2 = _acceleration(t + h, q1 + h * k3q1, q2 + h * k3q2, k4q1, k4q2, tau1,
                                   tau2, pa1, pa2, pa3, pg1, pg2, pg1_on_q1, pc21, fsign,
                                   fb1, fb2, ff1, ff2, fd1, fd2, fw, joint1)
            q1 += h6 * (w1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
            q2 += h6 * (w2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
            w1 += h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            w2 += h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        time_ns += period_ns
        if not (-pmax <= q1 <= pmax and -pmax <= q2 <= pmax):
            status = DIVERGED_POSITION
            break
        if not (-vmax <= w1 <= vmax and -vmax <= w2 <= vmax):
            status = DIVERGED_VELOCITY
            break
    if rows > 0:    # the last row's dt, as np.diff(t, append=t[-1] + (t[-1] - t[-2]))
        last = times[rows - 1]
        last_dt = (last + (last - times[rows - 2])) - last if rows > 1 else 0.0
        acc[0, IAE] += prev_abs_e1 * last_dt
        acc[1, IAE] += prev_abs_e2 * last_dt
    return status, rows, time_ns


@njit(cache=True, parallel=True)
def run_paper_arm(fparams, iparams, times, dt, period_ns, refs, noise, acc, theta_series,
                  status, rows, time_ns, logged):
    """
    Run every row of ``fparams`` / ``iparams`` (:data:`F_FIELDS`, :data:`I_FIELDS`).

    ``times`` (ticks,) are the tick times, ``dt`` the control period [s] and
    ``period_ns`` its integer nanoseconds (the plant's clock); ``refs`` (references,
    ticks, 6) the reference q_d, qdot_d, qddot_d per joint; ``noise`` (noisy runs,
    ticks, 4) the measurement noise added to q, qdot.  Writes ``acc`` (runs, 2,
    :data:`ACC_FIELDS`), ``theta_series`` (runs, ticks) and per run ``status``,
    ``rows`` (ticks logged), ``time_ns`` (the plant's clock at the end) and ``logged``
    (q1, q2, qd1, qd2 of the last row logged: a test compares them bit for bit).
    """
    for r in prange(fparams.shape[0]):
        for j in range(2):
            for m in range(acc.shape[2]):
                acc[r, j, m] = 0.0
            acc[r, j, LAST_OUTSIDE] = -1.0
            acc[r, j, MAX_LATE] = -np.inf
        s, n, t = _run(fparams[r], iparams[r], times, dt, period_ns, refs, noise, acc[r],
                       theta_series[r], logged[r])
        status[r] = s
        rows[r] = n
        time_ns[r] = t
