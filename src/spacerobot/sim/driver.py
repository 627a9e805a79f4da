"""The compiled closed-loop driver: RK4 (fixed step, with the funnel stage guard) and Dormand-Prince 5(4).

The closed-loop state is ``y = [q (m), dq (m), z (nz)]``. At every integrator stage the driver evaluates the
reference, the controller law (continuous time, or held over a zero-order-hold period), the actuator and the
plant's forward dynamics. Nothing is logged inside the right-hand side: the recorded command and torque are
recomputed from the recorded state at each output time, with the same pure functions.

Every output array is preallocated by the caller (so a batch can write straight into its slices):
``T (nrec)``, ``Y (nrec, ny)``, ``V (nrec, m)``, ``TAU (nrec, m)``, ``REF (nrec, 3m)`` and ``info (8)`` =
``[status, t_stop, cause, n_recorded, n_steps, n_rejected, n_rhs, 0]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..actuators import actuate_into
from ..model.kernels import forward_dynamics_into
from ..reference import reference_into
from .dispatch import WORKSPACE_SIZE, controller_law

# run status (info[0])
ST_OK, ST_DIVERGED, ST_LEFT_FUNNEL, ST_STEP_TOO_SMALL, ST_MAX_STEPS, ST_INTERNAL = 0, 1, 2, 3, 4, 5
STATUS_NAMES = {
    ST_OK: "ok",
    ST_DIVERGED: "diverged",
    ST_LEFT_FUNNEL: "left the funnel",
    ST_STEP_TOO_SMALL: "step size too small",
    ST_MAX_STEPS: "too many steps",
    ST_INTERNAL: "internal error",
}
# cause (info[2])
CAUSE_NONE, CAUSE_NONFINITE_STATE, CAUSE_STATE_LIMIT, CAUSE_NONFINITE_COMMAND = 0, 1, 2, 3
CAUSE_SINGULAR_MASS, CAUSE_BARRIER, CAUSE_ERROR_CONTROL, CAUSE_UNKNOWN_CONTROLLER = 4, 5, 6, 7
CAUSE_TEXT = {
    CAUSE_NONE: "",
    CAUSE_NONFINITE_STATE: "the state became non-finite (NaN or inf)",
    CAUSE_STATE_LIMIT: "the state exceeded state_limit in magnitude",
    CAUSE_NONFINITE_COMMAND: "the controller's command became non-finite",
    CAUSE_SINGULAR_MASS: "the mass matrix lost positive definiteness",
    CAUSE_BARRIER: "an integrator stage left the barrier's feasible set even at the smallest step dt_min",
    CAUSE_ERROR_CONTROL: "error control asked for a step below dt_min",
    CAUSE_UNKNOWN_CONTROLLER: "the driver does not know this controller kind",
}

# rhs return codes
_R_OK, _R_FUNNEL, _R_NONFINITE_CMD, _R_SINGULAR, _R_UNKNOWN = 0, 1, 2, 3, 4


@njit(cache=True)
def closed_loop_rhs(t, y, dy, m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws) -> int:
    """dy = f(t, y) of the closed loop; returns a code (0 ok, 1 outside funnel, 2 bad command, 3 singular D)."""
    ny = y.shape[0]
    q = y[:m]
    dq = y[m : 2 * m]
    qd = buf[0:m]
    dqd = buf[m : 2 * m]
    ddqd = buf[2 * m : 3 * m]
    v = buf[3 * m : 4 * m]
    tau = buf[4 * m : 5 * m]
    reference_into(refp, t, qd, dqd, ddqd)
    if hold:
        for i in range(m):
            v[i] = vh[i]
        for i in range(2 * m, ny):
            dy[i] = dzh[i - 2 * m]
    else:
        st = controller_law(ckind, t, q, dq, y[2 * m :], qd, dqd, ddqd, cp, v, dy[2 * m :], ws)
        if st == 1:
            return _R_FUNNEL
        if st != 0:
            return _R_UNKNOWN
    for i in range(m):
        if not np.isfinite(v[i]):
            return _R_NONFINITE_CMD
    actuate_into(ap, v, tau)
    for i in range(m):
        dy[i] = dq[i]
    if not forward_dynamics_into(rp, q, dq, tau, dy[m : 2 * m], Dw):
        return _R_SINGULAR
    return _R_OK


@njit(cache=True)
def _rk4_step(t, y, h, ynew, K, ytmp, m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws) -> int:
    ny = y.shape[0]
    st = closed_loop_rhs(t, y, K[0], m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + 0.5 * h * K[0, i]
    st = closed_loop_rhs(t + 0.5 * h, ytmp, K[1], m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + 0.5 * h * K[1, i]
    st = closed_loop_rhs(t + 0.5 * h, ytmp, K[2], m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + h * K[2, i]
    st = closed_loop_rhs(t + h, ytmp, K[3], m, rp, ap, refp, ckind, cp, hold, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    h6 = h / 6.0
    for i in range(ny):
        ynew[i] = y[i] + h6 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
    return 0


@njit(cache=True)
def _state_check(y, state_limit) -> int:
    worst = 0.0
    for i in range(y.shape[0]):
        a = abs(y[i])
        if not np.isfinite(a):
            return CAUSE_NONFINITE_STATE
        if a > worst:
            worst = a
    if worst > state_limit:
        return CAUSE_STATE_LIMIT
    return CAUSE_NONE


@njit(cache=True)
def _record(k, t, y, m, rp, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, buf, dzs, ws) -> int:
    ny = y.shape[0]
    T[k] = t
    for i in range(ny):
        Y[k, i] = y[i]
    qd = REF[k, 0:m]
    reference_into(refp, t, qd, REF[k, m : 2 * m], REF[k, 2 * m : 3 * m])
    st = 0
    if hold:
        for i in range(m):
            V[k, i] = vh[i]
    else:
        st = controller_law(ckind, t, y[:m], y[m : 2 * m], y[2 * m :], REF[k, 0:m], REF[k, m : 2 * m],
                            REF[k, 2 * m : 3 * m], cp, V[k], dzs, ws)
    actuate_into(ap, V[k], TAU[k])
    return st



@njit(cache=True)
def _rhs_cause(code) -> int:
    if code == _R_FUNNEL:
        return CAUSE_BARRIER
    if code == _R_NONFINITE_CMD:
        return CAUSE_NONFINITE_COMMAND
    if code == _R_SINGULAR:
        return CAUSE_SINGULAR_MASS
    return CAUSE_UNKNOWN_CONTROLLER


@njit(cache=True)
def run_closed_loop(y0, m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit,
                    max_steps, rp, ap, refp, ckind, cp, T, Y, V, TAU, REF, info) -> None:
    """Integrate the closed loop from t = 0 to t_final, writing the records and ``info`` (see module doc).

    method 0 = RK4 with fixed step ``dt`` (records every ``rec_every`` steps; ZOH every ``zoh_every`` steps
    if > 0); method 1 = Dormand-Prince 5(4) with initial step ``dt`` and records every ``rec_dt`` seconds.
    """
    ny = y0.shape[0]
    nz = ny - 2 * m
    nrec = T.shape[0]
    y = y0.copy()
    ynew = np.empty(ny)
    ytmp = np.empty(ny)
    K = np.empty((7, ny))
    buf = np.empty(5 * m)
    Dw = np.empty((m, m))
    ws = np.zeros(WORKSPACE_SIZE)
    vh = np.zeros(m)
    dzh = np.zeros(max(nz, 1))
    dzs = np.zeros(max(nz, 1))
    for i in range(8):
        info[i] = 0.0
    n_steps = 0
    n_rej = 0
    n_rhs = 0
    status = ST_OK
    cause = CAUSE_NONE
    t = 0.0
    t_stop = t_final
    hold = zoh_every > 0
    if hold:
        st = _zoh_sample(t, y, m, refp, ckind, cp, vh, dzh, buf, ws)
        if st != 0:
            status, cause = _fail_from_rhs(st)
            t_stop = 0.0
    st = _record(0, 0.0, y, m, rp, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, buf, dzs, ws)
    k = 1
    if status == ST_OK and st != 0:
        status, cause = _fail_from_rhs(1 if st == 1 else 4)
        t_stop = 0.0
    if status == ST_OK and method == 0:
        nsteps_total = (nrec - 1) * rec_every
        for step in range(nsteps_total):
            t = step * dt
            # guarded advance over [t, t + dt]: halve on a barrier violation, down to dt_min
            done = 0.0
            h = dt
            code = 0
            while dt - done > 1e-12 * dt:
                if h > dt - done:
                    h = dt - done
                code = _rk4_step(t + done, y, h, ynew, K, ytmp, m, rp, ap, refp, ckind, cp, hold, vh, dzh,
                                 buf, Dw, ws)
                n_rhs += 4
                if code == 0:
                    for i in range(ny):
                        y[i] = ynew[i]
                    done += h
                    if h < dt:
                        h = min(2.0 * h, dt)
                elif code == _R_FUNNEL:
                    n_rej += 1
                    h *= 0.5
                    if h < dt_min:
                        break
                else:
                    break
            n_steps += 1
            if code != 0:
                status, cause = _fail_from_rhs(code)
                t_stop = t + done
                break
            c = _state_check(y, state_limit)
            if c != CAUSE_NONE:
                status = ST_DIVERGED
                cause = c
                t_stop = (step + 1) * dt
                break
            if hold and (step + 1) % zoh_every == 0:
                st = _zoh_sample((step + 1) * dt, y, m, refp, ckind, cp, vh, dzh, buf, ws)
                if st != 0:
                    status, cause = _fail_from_rhs(st)
                    t_stop = (step + 1) * dt
                    break
            if (step + 1) % rec_every == 0:
                tr = (step + 1) * dt
                st = _record(k, tr, y, m, rp, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, buf, dzs, ws)
                k += 1
                if st != 0 and not hold:
                    status, cause = _fail_from_rhs(1 if st == 1 else 4)
                    t_stop = tr
                    break
    elif status == ST_OK:
        # Dormand-Prince 5(4) with FSAL, stepping onto every record time
        h = dt
        code = closed_loop_rhs(t, y, K[0], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
        n_rhs += 1
        if code != 0:
            status, cause = _fail_from_rhs(code)
            t_stop = 0.0
        while status == ST_OK and k < nrec:
            t_target = k * rec_dt
            if t_target > t_final:
                t_target = t_final
            if n_steps >= max_steps:
                status = ST_MAX_STEPS
                t_stop = t
                break
            if h > t_target - t:
                h = t_target - t
            code = _dopri_stage(t, y, h, ynew, ytmp, K, m, rp, ap, refp, ckind, cp, vh, dzh, buf, Dw, ws)
            n_rhs += 6
            n_steps += 1
            if code == _R_FUNNEL:
                n_rej += 1
                h *= 0.5
                if h < dt_min:
                    status, cause = _fail_from_rhs(code)
                    t_stop = t
                    break
                continue
            if code != 0:
                status, cause = _fail_from_rhs(code)
                t_stop = t
                break
            err = 0.0
            for i in range(ny):
                e = h * (71.0 / 57600.0 * K[0, i] - 71.0 / 16695.0 * K[2, i] + 71.0 / 1920.0 * K[3, i]
                         - 17253.0 / 339200.0 * K[4, i] + 22.0 / 525.0 * K[5, i] - 1.0 / 40.0 * K[6, i])
                sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
                err += (e / sc) ** 2
            err = np.sqrt(err / ny)
            if not np.isfinite(err):
                err = 1e10
            if err <= 1.0:
                for i in range(ny):
                    y[i] = ynew[i]
                    K[0, i] = K[6, i]
                if t_target - (t + h) <= 1e-12 * max(1.0, t_target):
                    t = t_target
                else:
                    t = t + h
                c = _state_check(y, state_limit)
                if c != CAUSE_NONE:
                    status = ST_DIVERGED
                    cause = c
                    t_stop = t
                    break
                fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
                h_next = h * fac
                if t == t_target:
                    st = _record(k, t, y, m, rp, ap, refp, ckind, cp, False, vh, T, Y, V, TAU, REF, buf, dzs, ws)
                    k += 1
                    if st != 0:
                        status, cause = _fail_from_rhs(1 if st == 1 else 4)
                        t_stop = t
                        break
                h = h_next
            else:
                n_rej += 1
                h = h * max(0.2, 0.9 * err ** -0.2)
                if h < dt_min:
                    status = ST_STEP_TOO_SMALL
                    cause = CAUSE_ERROR_CONTROL
                    t_stop = t
                    break
    info[0] = status
    info[1] = t_stop
    info[2] = cause
    info[3] = k
    info[4] = n_steps
    info[5] = n_rej
    info[6] = n_rhs


@njit(cache=True)
def _fail_from_rhs(code):
    if code == _R_FUNNEL:
        return ST_LEFT_FUNNEL, CAUSE_BARRIER
    if code == _R_UNKNOWN:
        return ST_INTERNAL, CAUSE_UNKNOWN_CONTROLLER
    return ST_DIVERGED, _rhs_cause(code)


@njit(cache=True)
def _zoh_sample(t, y, m, refp, ckind, cp, vh, dzh, buf, ws) -> int:
    qd = buf[0:m]
    dqd = buf[m : 2 * m]
    ddqd = buf[2 * m : 3 * m]
    reference_into(refp, t, qd, dqd, ddqd)
    st = controller_law(ckind, t, y[:m], y[m : 2 * m], y[2 * m :], qd, dqd, ddqd, cp, vh, dzh, ws)
    if st == 1:
        return _R_FUNNEL
    if st != 0:
        return _R_UNKNOWN
    for i in range(m):
        if not np.isfinite(vh[i]):
            return _R_NONFINITE_CMD
    return 0


@njit(cache=True)
def _dopri_stage(t, y, h, ynew, ytmp, K, m, rp, ap, refp, ckind, cp, vh, dzh, buf, Dw, ws) -> int:
    ny = y.shape[0]
    for i in range(ny):
        ytmp[i] = y[i] + h * (0.2 * K[0, i])
    st = closed_loop_rhs(t + 0.2 * h, ytmp, K[1], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + h * (3.0 / 40.0 * K[0, i] + 9.0 / 40.0 * K[1, i])
    st = closed_loop_rhs(t + 0.3 * h, ytmp, K[2], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + h * (44.0 / 45.0 * K[0, i] - 56.0 / 15.0 * K[1, i] + 32.0 / 9.0 * K[2, i])
    st = closed_loop_rhs(t + 0.8 * h, ytmp, K[3], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + h * (19372.0 / 6561.0 * K[0, i] - 25360.0 / 2187.0 * K[1, i]
                              + 64448.0 / 6561.0 * K[2, i] - 212.0 / 729.0 * K[3, i])
    st = closed_loop_rhs(t + 8.0 / 9.0 * h, ytmp, K[4], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ytmp[i] = y[i] + h * (9017.0 / 3168.0 * K[0, i] - 355.0 / 33.0 * K[1, i] + 46732.0 / 5247.0 * K[2, i]
                              + 49.0 / 176.0 * K[3, i] - 5103.0 / 18656.0 * K[4, i])
    st = closed_loop_rhs(t + h, ytmp, K[5], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    if st != 0:
        return st
    for i in range(ny):
        ynew[i] = y[i] + h * (35.0 / 384.0 * K[0, i] + 500.0 / 1113.0 * K[2, i] + 125.0 / 192.0 * K[3, i]
                              - 2187.0 / 6784.0 * K[4, i] + 11.0 / 84.0 * K[5, i])
    st = closed_loop_rhs(t + h, ynew, K[6], m, rp, ap, refp, ckind, cp, False, vh, dzh, buf, Dw, ws)
    return st


@njit(cache=True, parallel=True)
def run_batch(Y0, m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit,
              max_steps, RP, AP, REFP, ckind, CP, T, Y, V, TAU, REF, INFO) -> None:
    """Run many closed loops in parallel; row r of every input/output array belongs to run r."""
    for r in prange(Y0.shape[0]):
        run_closed_loop(Y0[r], m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min,
                        state_limit, max_steps, RP[r], AP[r], REFP[r], ckind, CP[r], T[r], Y[r], V[r], TAU[r],
                        REF[r], INFO[r])
