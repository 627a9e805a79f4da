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
from numba import literally, prange

from .._jit import kernel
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


@kernel(inline="always")
def _split_state(y, m, q, dq, z) -> None:
    """Copy y = [q, dq, z] into its parts (copies, not views: see _rk_stages)."""
    for i in range(m):
        q[i] = y[i]
        dq[i] = y[m + i]
    for i in range(y.shape[0] - 2 * m):
        z[i] = y[2 * m + i]


@kernel(inline="always")
def _checked_law(ckind, t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The controller law, its status mapped to an rhs code, and its command checked for finiteness."""
    st = controller_law(ckind, t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if st == 1:
        return _R_FUNNEL
    if st != 0:
        return _R_UNKNOWN
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return _R_NONFINITE_CMD
    return _R_OK


_ONE_STAGE_A = np.zeros((1, 1))
_ONE_STAGE_C = np.zeros(1)


@kernel
def closed_loop_rhs(t, y, dy, m, rp, ap, refp, ckind, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq,
                    dz, Dw, ws, ytmp, rec0) -> int:
    """dy = f(t, y) of the closed loop, for callers outside the driver (benchmarks, tests); allocates nothing.

    The scratch arrays are those of :func:`_rk_stages` (``ytmp`` of length ny, ``rec0`` of length 5m). Returns a
    code: 0 ok, 1 outside the funnel, 2 non-finite command, 3 singular mass matrix, 4 unknown law.
    """
    return _rk_stages(t, 0.0, y, dy.reshape((1, y.shape[0])), ytmp, _ONE_STAGE_A, _ONE_STAGE_C, 0, 1, m, rp, ap,
                      refp, ckind, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)


@kernel
def _rk_stages(t, h, y, K, ytmp, A, c, s_first, ns, m, rp, ap, refp, ckind, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd,
               v, tau, ddq, dz, Dw, ws, rec0) -> int:
    """Evaluate stages ``s_first..ns-1`` of an explicit Runge-Kutta step (tableau A, c) into the rows of K.

    The closed-loop right-hand side is written here once, inline: reference -> controller law (or the held
    command) -> actuator -> forward dynamics. Nothing is sliced: every scratch array is an argument, because
    array views and rebindings cost reference-counting traffic at every stage. Returns 0, or the code of the
    first failing stage (1 outside the funnel, 2 non-finite command, 3 singular D, 4 unknown law).

    Stage 0 is evaluated at (t, y) itself, so its reference, command and torque are what a record at t holds:
    they are kept in ``rec0 = [qd, dqd, ddqd, v, tau]`` and the driver records them without evaluating again.
    """
    ny = y.shape[0]
    nz = ny - 2 * m
    for s in range(s_first, ns):
        for i in range(ny):
            acc = y[i]
            for j in range(s):
                acc += h * A[s, j] * K[j, i]
            ytmp[i] = acc
        ts = t + c[s] * h
        _split_state(ytmp, m, q, dq, z)
        reference_into(refp, ts, qd, dqd, ddqd)
        if hold:
            for i in range(m):
                v[i] = vh[i]
            for i in range(nz):
                dz[i] = dzh[i]
        else:
            code = _checked_law(ckind, ts, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
            if code != _R_OK:
                return code
        actuate_into(ap, v, tau)
        if s == 0:
            for i in range(m):
                rec0[i] = qd[i]
                rec0[m + i] = dqd[i]
                rec0[2 * m + i] = ddqd[i]
                rec0[3 * m + i] = v[i]
                rec0[4 * m + i] = tau[i]
        if not forward_dynamics_into(rp, q, dq, tau, ddq, Dw):
            return _R_SINGULAR
        for i in range(m):
            K[s, i] = dq[i]
            K[s, m + i] = ddq[i]
        for i in range(nz):
            K[s, 2 * m + i] = dz[i]
    return _R_OK


@kernel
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


@kernel
def _record(k, t, y, m, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, q, dq, z, qd, dqd, ddqd, v, tau, dz,
            ws) -> int:
    """Store record k: the state, the reference, and the command/torque recomputed from the state."""
    ny = y.shape[0]
    T[k] = t
    for i in range(ny):
        Y[k, i] = y[i]
    _split_state(y, m, q, dq, z)
    reference_into(refp, t, qd, dqd, ddqd)
    st = 0
    if hold:
        for i in range(m):
            v[i] = vh[i]
    else:
        st = controller_law(ckind, t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    actuate_into(ap, v, tau)
    for i in range(m):
        REF[k, i] = qd[i]
        REF[k, m + i] = dqd[i]
        REF[k, 2 * m + i] = ddqd[i]
        V[k, i] = v[i]
        TAU[k, i] = tau[i]
    return st


@kernel
def _zoh_sample(t, y, m, refp, ckind, cp, vh, dzh, q, dq, z, qd, dqd, ddqd, ws) -> int:
    """Sample the controller at t and hold its command (and state derivative) until the next sample."""
    _split_state(y, m, q, dq, z)
    reference_into(refp, t, qd, dqd, ddqd)
    return _checked_law(ckind, t, q, dq, z, qd, dqd, ddqd, cp, vh, dzh, ws)


@kernel
def _rhs_cause(code) -> int:
    if code == _R_FUNNEL:
        return CAUSE_BARRIER
    if code == _R_NONFINITE_CMD:
        return CAUSE_NONFINITE_COMMAND
    if code == _R_SINGULAR:
        return CAUSE_SINGULAR_MASS
    return CAUSE_UNKNOWN_CONTROLLER


@kernel
def _fail_from_rhs(code):
    if code == _R_FUNNEL:
        return ST_LEFT_FUNNEL, CAUSE_BARRIER
    if code == _R_UNKNOWN:
        return ST_INTERNAL, CAUSE_UNKNOWN_CONTROLLER
    return ST_DIVERGED, _rhs_cause(code)


@kernel
def run_closed_loop(y0, m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit,
                    max_steps, rp, ap, refp, ckind, cp, T, Y, V, TAU, REF, info) -> None:
    """Integrate the closed loop (see :func:`_run_closed_loop`).

    The controller kind is made a compile-time literal, so Numba compiles (and caches) one specialisation of
    the single driver source per controller law, with the dispatch branches pruned: no per-stage dispatch
    and no reference-counting traffic across it.
    """
    _run_closed_loop(y0, m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit,
                     max_steps, rp, ap, refp, literally(ckind), cp, T, Y, V, TAU, REF, info)


# Butcher tableaux: classical RK4 and Dormand-Prince 5(4) (7 stages, FSAL, e = b5 - b4)
_RK4_A = np.array([[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
_RK4_B = np.array([1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0])
_RK4_C = np.array([0.0, 0.5, 0.5, 1.0])
_DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0],
])
_DP_C = np.array([0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0])
_DP_E = np.array([71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0,
                  -1.0 / 40.0])
# Dormand-Prince's continuous extension (Hairer, Norsett, Wanner, dopri5): 4th order inside a step
_DP_D = np.array([-12715105075.0 / 11282082432.0, 0.0, 87487479700.0 / 32700410799.0,
                  -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0,
                  69997945.0 / 29380423.0])


@kernel
def _dopri_dense(theta, h, y0, y1, K, out) -> None:
    """out = y(t + theta h) from an accepted Dormand-Prince step (y0 -> y1, stages K, K[6] = f(t + h, y1))."""
    for i in range(y0.shape[0]):
        r2 = y1[i] - y0[i]
        r3 = h * K[0, i] - r2
        r4 = r2 - h * K[6, i] - r3
        r5 = 0.0
        for j in range(7):
            r5 += _DP_D[j] * K[j, i]
        r5 *= h
        out[i] = y0[i] + theta * (r2 + (1.0 - theta) * (r3 + theta * (r4 + (1.0 - theta) * r5)))


@kernel
def _run_closed_loop(y0, m, t_final, dt, method, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit,
                     max_steps, rp, ap, refp, ckind, cp, T, Y, V, TAU, REF, info) -> None:
    """Integrate the closed loop from t = 0 to t_final, writing the records and ``info`` (see module doc).

    method 0 = RK4 with fixed step ``dt`` (records every ``rec_every`` steps; ZOH every ``zoh_every`` steps
    if > 0); method 1 = Dormand-Prince 5(4) with initial step ``dt``, steps set by error control alone, and
    records every ``rec_dt`` seconds from its continuous extension.
    """
    ny = y0.shape[0]
    nz = ny - 2 * m
    nzz = max(nz, 1)
    nrec = T.shape[0]
    y = y0.copy()
    ynew = np.empty(ny)
    ytmp = np.empty(ny)
    K = np.zeros((7, ny))
    q = np.zeros(m)
    dq = np.zeros(m)
    z = np.zeros(nzz)
    qd = np.zeros(m)
    dqd = np.zeros(m)
    ddqd = np.zeros(m)
    v = np.zeros(m)
    tau = np.zeros(m)
    ddq = np.zeros(m)
    dz = np.zeros(nzz)
    Dw = np.zeros((m, m))
    ws = np.zeros(WORKSPACE_SIZE)
    vh = np.zeros(m)
    dzh = np.zeros(nzz)
    rec0 = np.zeros(5 * m)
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
    c0 = _state_check(y, state_limit)
    if c0 != CAUSE_NONE:  # the initial state itself is out of bounds: report it at t = 0
        status = ST_DIVERGED
        cause = c0
        t_stop = 0.0
    if hold and status == ST_OK:
        st = _zoh_sample(t, y, m, refp, ckind, cp, vh, dzh, q, dq, z, qd, dqd, ddqd, ws)
        if st != 0:
            status, cause = _fail_from_rhs(st)
            t_stop = 0.0
    st = _record(0, 0.0, y, m, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, q, dq, z, qd, dqd, ddqd, v,
                 tau, dz, ws)
    k = 1
    if status == ST_OK and st != 0:
        status, cause = _fail_from_rhs(_R_FUNNEL if st == 1 else _R_UNKNOWN)
        t_stop = 0.0
    if status == ST_OK and method == 0:
        nsteps_total = round(t_final / dt)
        # A record at the end of a step stores t and y at once; its reference, command and torque are taken from
        # stage 0 of the next step (evaluated at that very (t, y)), so recording costs no extra law evaluation.
        # ``pending`` is the record still waiting for them; a run that ends leaves it to an explicit _record.
        pending = -1
        for step in range(nsteps_total):
            t = step * dt
            # guarded advance over [t, t + dt]: halve on a barrier violation, down to dt_min
            done = 0.0
            h = dt
            code = 0
            while dt - done > 1e-12 * dt:
                if h > dt - done:
                    h = dt - done
                code = _rk_stages(t + done, h, y, K, ytmp, _RK4_A, _RK4_C, 0, 4, m, rp, ap, refp, ckind, cp, hold,
                                  vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
                n_rhs += 4
                if code == 0:
                    if pending >= 0:  # stage 0 of the first successful (sub)step ran at the pending record
                        for i in range(3 * m):
                            REF[pending, i] = rec0[i]
                        for i in range(m):
                            V[pending, i] = rec0[3 * m + i]
                            TAU[pending, i] = rec0[4 * m + i]
                        pending = -1
                    for i in range(ny):
                        y[i] += h * (_RK4_B[0] * K[0, i] + _RK4_B[1] * K[1, i] + _RK4_B[2] * K[2, i]
                                     + _RK4_B[3] * K[3, i])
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
                st = _zoh_sample((step + 1) * dt, y, m, refp, ckind, cp, vh, dzh, q, dq, z, qd, dqd, ddqd, ws)
                if st != 0:
                    status, cause = _fail_from_rhs(st)
                    t_stop = (step + 1) * dt
                    break
            if (step + 1) % rec_every == 0 or step + 1 == nsteps_total:
                T[k] = (step + 1) * dt
                for i in range(ny):
                    Y[k, i] = y[i]
                pending = k
                k += 1
        if pending >= 0:  # the last record (or one whose next step never completed stage 0): evaluate it here
            st = _record(pending, T[pending], Y[pending], m, ap, refp, ckind, cp, hold, vh, T, Y, V, TAU, REF, q,
                         dq, z, qd, dqd, ddqd, v, tau, dz, ws)
            if st != 0 and status == ST_OK and not hold:
                status, cause = _fail_from_rhs(_R_FUNNEL if st == 1 else _R_UNKNOWN)
                t_stop = T[pending]
    elif status == ST_OK:
        # Dormand-Prince 5(4) with FSAL (stage 7 of a step is stage 1 of the next). Steps are chosen by error
        # control alone; records inside a step come from the method's 4th-order continuous extension.
        h = dt
        code = _rk_stages(t, 0.0, y, K, ytmp, _DP_A, _DP_C, 0, 1, m, rp, ap, refp, ckind, cp, False, vh, dzh, q,
                          dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
        n_rhs += 1
        if code != 0:
            status, cause = _fail_from_rhs(code)
            t_stop = 0.0
        while status == ST_OK and k < nrec:
            if n_steps >= max_steps:
                status = ST_MAX_STEPS
                t_stop = t
                break
            if h > t_final - t:
                h = t_final - t
            # stages 2..7 (stage 1 is K[0], from the last stage of the previous step: FSAL)
            code = _rk_stages(t, h, y, K, ytmp, _DP_A, _DP_C, 1, 7, m, rp, ap, refp, ckind, cp, False, vh, dzh,
                              q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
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
            # the 7th stage's argument is the 5th-order solution; rebuild it, and the error estimate
            err = 0.0
            for i in range(ny):
                acc = y[i]
                e = 0.0
                for j in range(7):
                    acc += h * _DP_A[6, j] * K[j, i]
                    e += h * _DP_E[j] * K[j, i]
                ynew[i] = acc
                sc = atol + rtol * max(abs(y[i]), abs(acc))
                err += (e / sc) ** 2
            err = np.sqrt(err / ny)
            if not np.isfinite(err):
                err = 1e10
            if err > 1.0:
                n_rej += 1
                h = h * max(0.2, 0.9 * err ** -0.2)
                if h < dt_min:
                    status = ST_STEP_TOO_SMALL
                    cause = CAUSE_ERROR_CONTROL
                    t_stop = t
                    break
                continue
            t_new = t + h
            if t_final - t_new <= 1e-12 * max(1.0, t_final):
                t_new = t_final
            c = _state_check(ynew, state_limit)
            if c != CAUSE_NONE:
                status = ST_DIVERGED
                cause = c
                t_stop = t_new
                break
            # records at the grid times in (t, t_new]: dense output between y (theta = 0) and ynew (theta = 1)
            while k < nrec:
                t_rec = min(k * rec_dt, t_final)
                if t_rec > t_new * (1.0 + 1e-12) + 1e-300:
                    break
                theta = (t_rec - t) / h
                if theta >= 1.0 - 1e-12:
                    for i in range(ny):
                        ytmp[i] = ynew[i]
                else:
                    _dopri_dense(theta, h, y, ynew, K, ytmp)
                st = _record(k, t_rec, ytmp, m, ap, refp, ckind, cp, False, vh, T, Y, V, TAU, REF, q, dq, z, qd,
                             dqd, ddqd, v, tau, dz, ws)
                k += 1
                if st != 0:
                    status, cause = _fail_from_rhs(_R_FUNNEL if st == 1 else _R_UNKNOWN)
                    t_stop = t_rec
                    break
            for i in range(ny):
                y[i] = ynew[i]
                K[0, i] = K[6, i]
            t = t_new
            h *= 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
    info[0] = status
    info[1] = t_stop
    info[2] = cause
    info[3] = k
    info[4] = n_steps
    info[5] = n_rej
    info[6] = n_rhs


@kernel
def run_batch(Y0, m, t_final, dt, method, RTOL, ATOL, rec_every, rec_dt, zoh_every, DT_MIN, STATE_LIMIT,
              MAX_STEPS, RP, AP, REFP, ckind, CP, T, Y, V, TAU, REF, INFO) -> None:
    """Run many closed loops in parallel; row r of every input/output array belongs to run r.

    The time grid, method and controller kind are shared; tolerances, dt_min, state_limit and max_steps are
    per run (arrays).
    """
    _run_batch(Y0, m, t_final, dt, method, RTOL, ATOL, rec_every, rec_dt, zoh_every, DT_MIN, STATE_LIMIT,
               MAX_STEPS, RP, AP, REFP, literally(ckind), CP, T, Y, V, TAU, REF, INFO)


@kernel(parallel=True)
def _run_batch(Y0, m, t_final, dt, method, RTOL, ATOL, rec_every, rec_dt, zoh_every, DT_MIN, STATE_LIMIT,
               MAX_STEPS, RP, AP, REFP, ckind, CP, T, Y, V, TAU, REF, INFO) -> None:
    for r in prange(Y0.shape[0]):
        _run_closed_loop(Y0[r], m, t_final, dt, method, RTOL[r], ATOL[r], rec_every, rec_dt, zoh_every, DT_MIN[r],
                         STATE_LIMIT[r], MAX_STEPS[r], RP[r], AP[r], REFP[r], ckind, CP[r], T[r], Y[r], V[r],
                         TAU[r], REF[r], INFO[r])
