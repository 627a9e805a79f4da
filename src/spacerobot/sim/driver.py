"""The compiled closed-loop driver: RK4 (fixed step, with the funnel stage guard) and Dormand-Prince 5(4).

The closed-loop state is ``y = [q (m), dq (m), z (nz)]``. At every integrator stage the driver evaluates the
reference, the controller law (continuous time, or held over a zero-order-hold period), the actuator and the
plant's forward dynamics. Nothing is logged inside the right-hand side: the recorded command and torque are
recomputed from the recorded state at each output time, with the same pure functions.

**One compiled driver serves every law.** The controller law and the reference are *first-class function*
arguments (:data:`~spacerobot.control.base.LAW_TYPE`, :data:`~spacerobot.reference.REFERENCE_TYPE`): each
entry point is compiled once for :data:`RUN_SIGNATURE` (or loaded from Numba's cache) and then locked, so a new
law, built in or a user's, costs only its own compilation, and editing one law recompiles nothing else. There is
one entry per integrator (:func:`run_rk4`, :func:`run_dopri5`), so a process compiles only the method it uses. The
record store (recording or metric mode), the zero-order-hold sampler, the stage evaluator and the record are
first-class arguments too (:func:`helpers`): a run compiles only those it uses, once for both entries. The
dopri5 entry alone calls *inlined twins* of :func:`_rk_stages` and :func:`_record` directly instead (its
``stages`` and ``record`` arguments are unused; :func:`_inlined_twin`: the same Python code compiled again under
another name, which LLVM must inline). With about 2.3 records per step, the first-class calls had cost about 12 % of
a PD campaign run's CPU, and the ~30 arguments of each direct call (25 arrays of 7 machine words) another 25-30 %
(MBFT 7 % and 10-15 %), with the same results bit for bit; the price is 3.5-4.5 s more compilation of that entry,
once per cache (docs/derivation.md section 14). The rk4 entry, which the cold-start targets time, keeps the shared
first-class helpers, and its first run compiles neither twin.

Every array, scratch (:func:`workspace`, y starting as y0) and output, is preallocated by the caller:
``T (nrec)``, ``Y (nrec, ny)``, ``V (nrec, m)``, ``TAU (nrec, m)``, ``REF (nrec, 3m)`` and ``info (8)`` =
``[status, t_stop, cause, n_recorded, n_steps, n_rejected, n_rhs, stop]``: ``stop`` (:data:`INFO_STOP`) is
an input, polled at the start of every step; another thread sets it != 0 to end the run there
(:data:`ST_INTERRUPTED`; sim/interrupt.py, so that Ctrl-C stops a long compiled run within a step). The
driver resets it to 0 when it finishes.

**Metric mode.** With ``mp`` not empty, a record is not stored: its time goes to ``T[k]`` and the rest is folded
into per-coordinate accumulators ``MACC (m, NACC)`` (:func:`_accumulate`; the weight norms of a network
controller into ``WN (nrec, m)``), from which :mod:`spacerobot.sim.streaming` finishes the metrics of
:mod:`spacerobot.metrics`. ``Y``, ``V``, ``TAU`` and ``REF`` then need one row (rk4 keeps the record waiting for
its command there). The records, hence the metrics' grid, are the same in both modes; with ``mp`` empty
(``MACC``, ``WN`` of size 0) the driver is the recording one, unchanged.

Why one module of ~550 lines: both integrator entries share every helper here, and Numba caches per source
file, so the compiled driver stays one cache unit (one edit, one recompile of exactly the driver).

Compile-time notes (measured, docs/derivation.md "Implementation notes"): Numba's front end costs roughly 5-15 ms
per source statement, so the driver keeps statements few; integer constants and global arrays are never passed
to helpers (Numba would compile one specialisation per constant), and scratch is allocated in one place.
"""

from __future__ import annotations

import types as pytypes

import numpy as np
from numba import types
from numba.core.dispatcher import Dispatcher

from .._jit import borrow, fast_function_argument, kernel, python_twin
from ..actuators import actuate_into
from ..control.base import LAW_TYPE
from ..environment import add_disturbance
from ..model.kernels import forward_dynamics_into
from ..reference import REFERENCE_TYPE

# run status (info[0])
ST_OK, ST_DIVERGED, ST_LEFT_FUNNEL, ST_STEP_TOO_SMALL, ST_MAX_STEPS, ST_INTERNAL = 0, 1, 2, 3, 4, 5
ST_INTERRUPTED = 6  #: the caller set info[INFO_STOP] (sim/interrupt.py: Ctrl-C); _run raises, no result has it
#: the slot of ``info`` the driver polls at every step: the caller sets it != 0 (from another thread) to stop
INFO_STOP = 7
# cause (info[2])
CAUSE_NONE, CAUSE_NONFINITE_STATE, CAUSE_STATE_LIMIT, CAUSE_NONFINITE_COMMAND = 0, 1, 2, 3
CAUSE_SINGULAR_MASS, CAUSE_BARRIER, CAUSE_ERROR_CONTROL, CAUSE_LAW_STATUS = 4, 5, 6, 7
CAUSE_NONFINITE_DERIVATIVE, CAUSE_BARRIER_SAMPLED, CAUSE_BARRIER_INITIAL, CAUSE_NONFINITE_STAGE = 8, 9, 10, 11
CAUSE_TEXT = {
    CAUSE_NONE: "",
    CAUSE_NONFINITE_STATE: "the state became non-finite (NaN or inf)",
    CAUSE_STATE_LIMIT: "the state exceeded state_limit in magnitude",
    CAUSE_NONFINITE_COMMAND: "the controller's command became non-finite",
    CAUSE_SINGULAR_MASS: "the mass matrix lost positive definiteness",
    CAUSE_BARRIER: "an integrator stage left the barrier's feasible set even at the smallest step dt_min",
    CAUSE_ERROR_CONTROL: "error control asked for a step below dt_min",
    CAUSE_LAW_STATUS: "the controller law returned a status other than 0 (ok) or 1 (outside the funnel)",
    CAUSE_NONFINITE_DERIVATIVE: "the state derivative was non-finite (NaN or inf) at every step size down to dt_min "
                                "(the law's v or dz, or the dynamics)",
    CAUSE_BARRIER_SAMPLED: "the sampled controller found a barrier outside its feasible set at a sample (a sampled "
                           "law cannot shorten its step to stay inside)",
    CAUSE_BARRIER_INITIAL: "the initial state is outside the barrier's feasible set",
    CAUSE_NONFINITE_STAGE: "a stage of the step reached a non-finite state (NaN or inf): the torque or the "
                           "accelerations grew beyond what float64 holds",
}

#: metric mode: the accumulator columns of one coordinate, ``MACC[j, c]`` (c in this order; "c_*" are the Neumaier
#: compensations of the sum before them; "*_prev" the previous record's values). Zero-initialised except
#: ``inside_after`` (1).
ACC_COLUMNS = ("n", "sum_e2", "c_e2", "n_after", "sum_e2_after", "c_e2_after", "mean_e", "m2_e", "c_m2_e",
               "max_abs_e_after", "settle_t", "outside_last", "outside_any", "inside_after", "peak_v", "peak_tau",
               "peak_tau_initial", "effort", "c_effort", "tv", "c_tv", "t_prev", "tau_prev", "v_prev")
NACC = len(ACC_COLUMNS)

# rhs return codes
_R_OK, _R_FUNNEL, _R_NONFINITE_CMD, _R_SINGULAR, _R_UNKNOWN, _R_NONFINITE_STAGE = 0, 1, 2, 3, 4, 5


@kernel(refcounts=False)
def _split_state(y, m, q, dq, z) -> None:
    """Copy y = [q, dq, z] into its parts (copies, not views: see _rk_stages)."""
    for i in range(m):
        q[i] = y[i]
        dq[i] = y[m + i]
    for i in range(y.shape[0] - 2 * m):
        z[i] = y[2 * m + i]


@kernel(inline="always")
def _command(t, y, m, ref, refp, law, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, dz, ws) -> int:
    """Reference and command at (t, y): qd, dqd, ddqd, and v, dz from the law (or the held vh, dzh).

    Returns an rhs code: the law's status mapped (1 outside the funnel, other non-zero: unknown status), or a
    non-finite command. Inlined into its callers (Numba IR): as a call at every stage it cost about 25 % of a
    PD run, in argument passing and reference counting.
    """
    _split_state(y, m, q, dq, z)
    ref(refp, t, qd, dqd, ddqd)
    if hold:
        for i in range(m):
            v[i] = vh[i]
        for i in range(y.shape[0] - 2 * m):
            dz[i] = dzh[i]
        return _R_OK
    st = law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if st == 1:
        return _R_FUNNEL
    if st != 0:
        return _R_UNKNOWN
    for i in range(m):
        if not np.isfinite(v[i]):  # the law's fault only if the state it was given was finite
            return _R_NONFINITE_CMD if _finite_state(q, dq, m) else _R_NONFINITE_STAGE
    return _R_OK


@kernel(refcounts=False)
def _rk_stages(t, h, y, K, ytmp, A, c, s_first, ns, m, rp, ap, ref, refp, law, cp, dist, hold, vh, dzh, q, dq, z,
               qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0) -> int:
    """Evaluate stages ``s_first..ns-1`` of an explicit Runge-Kutta step (tableau A, c) into the rows of K.

    The closed-loop right-hand side is written here once: reference -> controller law (or the held command) ->
    actuator (+ the external disturbance ``dist``, if any) -> forward dynamics. Nothing is sliced: every
    scratch array is an argument, because array views and
    rebindings cost reference-counting traffic at every stage. Returns 0, or the code of the first failing stage
    (1 outside the funnel, 2 non-finite command, 3 singular D, 4 unknown law status).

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
        code = _command(ts, ytmp, m, ref, refp, law, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, dz, ws)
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
        if dist.shape[0] > 0:  # the recorded tau stays the actuator's
            add_disturbance(dist, ts, tau)
        if not forward_dynamics_into(rp, q, dq, tau, ddq, Dw):  # a NaN angle makes D NaN too: say which
            return _R_SINGULAR if _finite_state(q, dq, m) and _all_finite(tau, m) else _R_NONFINITE_STAGE
        for i in range(m):
            K[s, i] = dq[i]
            K[s, m + i] = ddq[i]
        for i in range(nz):
            K[s, 2 * m + i] = dz[i]
    return _R_OK


@kernel(refcounts=False)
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


@kernel(inline="always")
def _kadd(s, c, x):
    """Neumaier's compensated sum: (s + x, the running compensation c); the sum is s + c."""
    t = s + x
    if abs(s) >= abs(x):
        c += (s - t) + x
    else:
        c += (x - t) + s
    return t, c


@kernel(inline="always")
def _nanmax(a, b):
    """max(a, b) that keeps a NaN once seen (as np.max does)."""
    return a if (a != a or b <= a) else b


@kernel(refcounts=False)
def _accumulate(k, t, y, m, rec0, mp, A, WN) -> None:
    """Fold record k (time t, state y, ``rec0``) into the per-coordinate metric accumulators ``A (m, NACC)``.

    ``mp = [funnel packed (10 per coordinate, control/funnel.py), initial_window, n_nodes, weight columns
    (n_nodes x m, node-major)]``. Records arrive in order k = 0, 1, ...; sums are compensated (Neumaier), the
    variance is Welford's with a compensated M2. The weight norms ``|W_j|`` go to ``WN[k]`` (metrics.py finds
    their summaries from that history: their windows depend on when the run ends).
    """
    iw = mp[10 * m]
    nn = np.int64(mp[10 * m + 1])
    for j in range(m):
        e = y[j] - rec0[j]
        v = rec0[3 * m + j]
        tau = rec0[4 * m + j]
        b = 10 * j
        s = np.sin(mp[b + 7] * t)
        inside = (e > -(mp[b + 3] + mp[b + 4] * s)) and (e < mp[b + 5] + mp[b + 6] * s)
        n = A[j, 0] + 1.0
        A[j, 0] = n
        A[j, 1], A[j, 2] = _kadd(A[j, 1], A[j, 2], e * e)
        d = e - A[j, 6]
        A[j, 6] += d / n
        A[j, 7], A[j, 8] = _kadd(A[j, 7], A[j, 8], d * (e - A[j, 6]))
        if t >= mp[b]:
            A[j, 3] += 1.0
            A[j, 4], A[j, 5] = _kadd(A[j, 4], A[j, 5], e * e)
            A[j, 9] = _nanmax(A[j, 9], abs(e))
            if not inside:
                A[j, 13] = 0.0
        if not inside:
            A[j, 11] = 1.0
            A[j, 12] = 1.0
        elif A[j, 11] == 1.0:
            A[j, 10] = t
            A[j, 11] = 0.0
        A[j, 14] = _nanmax(A[j, 14], abs(v))
        A[j, 15] = _nanmax(A[j, 15], abs(tau))
        if t <= iw:
            A[j, 16] = _nanmax(A[j, 16], abs(tau))
        if k > 0:
            A[j, 17], A[j, 18] = _kadd(A[j, 17], A[j, 18], (t - A[j, 21]) * (tau * tau + A[j, 22] * A[j, 22]) / 2.0)
            A[j, 19], A[j, 20] = _kadd(A[j, 19], A[j, 20], abs(v - A[j, 23]))
        A[j, 21] = t
        A[j, 22] = tau
        A[j, 23] = v
        if nn > 0:
            acc = 0.0
            for a in range(nn):
                w = y[2 * m + np.int64(mp[10 * m + 2 + a * m + j])]
                acc += w * w
            WN[k, j] = np.sqrt(acc)


@kernel(refcounts=False)
def _store_metrics(k, t, y, m, rec0, T, Y, V, TAU, REF, mp, A, WN) -> None:
    """Metric mode's :func:`_store` (the same signature, :data:`STORE_TYPE`): record k's time to T[k], the rest
    folded into the accumulators; ``Y``, ``V``, ``TAU``, ``REF`` are not written."""
    T[k] = t
    _accumulate(k, t, y, m, rec0, mp, A, WN)


@kernel(refcounts=False)
def _store(k, t, y, m, rec0, T, Y, V, TAU, REF, mp, A, WN) -> None:
    """Write record k: time, state and ``rec0 = [qd, dqd, ddqd, v, tau]`` (``mp``, ``A``, ``WN``: unused, for the
    one signature :data:`STORE_TYPE` that metric mode's :func:`_store_metrics` shares)."""
    T[k] = t
    for i in range(y.shape[0]):
        Y[k, i] = y[i]
    for i in range(3 * m):
        REF[k, i] = rec0[i]
    for i in range(m):
        V[k, i] = rec0[3 * m + i]
        TAU[k, i] = rec0[4 * m + i]


@kernel(refcounts=False)
def _record(k, t, y, m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF, mp, A, WN, q, dq, z, qd,
            dqd, ddqd, v, tau, dz, ws, rec0) -> int:
    """Record k: the command and torque recomputed from the state (t, y), then ``store`` (:func:`_store`, or
    metric mode's :func:`_store_metrics`: a first-class function, so that the driver compiles neither into itself).

    Returns the rhs code of that evaluation; a record whose command is non-finite is still stored (it shows
    the divergence), so only the funnel and unknown-status codes are failures here.
    """
    code = _command(t, y, m, ref, refp, law, cp, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, dz, ws)
    actuate_into(ap, v, tau)
    for i in range(m):
        rec0[i] = qd[i]
        rec0[m + i] = dqd[i]
        rec0[2 * m + i] = ddqd[i]
        rec0[3 * m + i] = v[i]
        rec0[4 * m + i] = tau[i]
    store(k, t, y, m, rec0, T, Y, V, TAU, REF, mp, A, WN)
    return _R_OK if code == _R_NONFINITE_CMD or code == _R_NONFINITE_STAGE else code  # noqa: SIM109 - compiled


def _inlined_twin(fn, name: str):
    """Kernel ``fn`` compiled again under ``name``, to be inlined by LLVM into its callers: the same Python code
    (one source), its own Numba cache entry (Numba names those by the function's qualified name), no reference
    counting and no wrappers of its own (nothing calls it from Python or as a first-class function)."""
    if not isinstance(fn, Dispatcher):  # NUMBA_DISABLE_JIT=1: every kernel is its plain Python function
        return fn
    py = fn.py_func
    twin = pytypes.FunctionType(py.__code__, py.__globals__, name, py.__defaults__, py.__closure__)
    twin.__qualname__ = name
    twin.__doc__ = f"{py.__name__}, inlined into its callers (sim/driver.py::_inlined_twin)."
    return kernel(twin, refcounts=False, forceinline=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)


#: what the dopri5 entry calls: the stage evaluator and the record, inlined (the rk4 entry receives _rk_stages and
#: _record themselves as first-class functions, so a run with rk4 compiles neither twin)
_rk_stages_inlined = _inlined_twin(_rk_stages, "_rk_stages_inlined")
_record_inlined = _inlined_twin(_record, "_record_inlined")


@kernel(refcounts=False)
def _sample(j, t, y, ymeas, noise, quanta, delay, vbuf, m, ref, refp, law, cp, vh, dzh, q, dq, z, qd, dqd, ddqd,
            vnew, ws) -> int:
    """Zero-order-hold sample j at time t: the law sees the measured state (y + noise row j, q quantised to
    ``quanta``), and its command acts ``delay`` samples later (0 before the first one arrives). With no noise,
    no quantisation and no delay this is exactly the law at (t, y), held."""
    for i in range(y.shape[0]):
        ymeas[i] = y[i]
    if noise.shape[0] > 0:
        for i in range(2 * m):
            ymeas[i] += noise[j, i]
    if quanta.shape[0] > 0:
        for i in range(m):
            if quanta[i] > 0.0:
                ymeas[i] = quanta[i] * np.rint(ymeas[i] / quanta[i])
    live = np.bool_(False)
    if delay == 0:
        return _command(t, ymeas, m, ref, refp, law, cp, live, vh, dzh, q, dq, z, qd, dqd, ddqd, vh, dzh, ws)
    code = _command(t, ymeas, m, ref, refp, law, cp, live, vh, dzh, q, dq, z, qd, dqd, ddqd, vnew, dzh, ws)
    slot = j % (delay + 1)
    for i in range(m):
        vbuf[slot, i] = vnew[i]
    for i in range(m):
        vh[i] = vbuf[(j - delay) % (delay + 1), i] if j >= delay else 0.0
    return code


@kernel(refcounts=False)
def _no_sample(j, t, y, ymeas, noise, quanta, delay, vbuf, m, ref, refp, law, cp, vh, dzh, q, dq, z, qd, dqd, ddqd,
               vnew, ws) -> int:
    """:data:`SAMPLE_TYPE` for a run without zero-order hold (never called): so that such a run does not compile
    :func:`_sample`."""
    return _R_OK


@kernel
def _fail_at(code, cause_if_barrier):
    """(status, cause) of a failing law evaluation where no step can be shortened (at t = 0, at a sample): a
    barrier violation is ``cause_if_barrier``; anything else as :func:`_fail_from_rhs`."""
    if code == _R_FUNNEL:
        return ST_LEFT_FUNNEL, cause_if_barrier
    return _fail_from_rhs(code)


@kernel
def _fail_from_rhs(code):
    """(status, cause) of a failing rhs code."""
    if code == _R_FUNNEL:
        return ST_LEFT_FUNNEL, CAUSE_BARRIER
    if code == _R_UNKNOWN:
        return ST_INTERNAL, CAUSE_LAW_STATUS
    if code == _R_NONFINITE_CMD:
        return ST_DIVERGED, CAUSE_NONFINITE_COMMAND
    if code == _R_NONFINITE_STAGE:
        return ST_DIVERGED, CAUSE_NONFINITE_STAGE
    return ST_DIVERGED, CAUSE_SINGULAR_MASS


@kernel(refcounts=False)
def _all_finite(x, m):
    """True if x[0..m-1] are finite."""
    for i in range(m):  # noqa: SIM110 - compiled: a loop, not a generator
        if not np.isfinite(x[i]):
            return False
    return True


@kernel(refcounts=False)
def _finite_state(q, dq, m):
    """True if a stage's q and dq are finite (then a non-finite command is the law's, and a failed solve with a
    finite torque means a singular mass matrix)."""
    return _all_finite(q, m) and _all_finite(dq, m)


def workspace(y0: np.ndarray, m: int, nws: int) -> tuple[np.ndarray, ...]:
    """Every scratch array of one run, allocated in Python (so the driver compiles no allocation):
    (y, ynew, ytmp, K, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, vh, dzh, rec0); y starts as y0."""
    ny = y0.shape[0]
    nzz = max(ny - 2 * m, 1)
    z = np.zeros
    return (np.array(y0, dtype=np.float64), z(ny), z(ny), z((7, ny)), z(m), z(m), z(nzz), z(m), z(m), z(m), z(m),
            z(m), z(m), z(nzz), z((m, m)), z(max(nws, 1)), z(m), z(nzz), z(5 * m))


@kernel
def _finish(info, status, t_stop, cause, k, n_steps, n_rej, n_rhs) -> None:
    info[0] = status
    info[1] = t_stop
    info[2] = cause
    info[3] = k
    info[4] = n_steps
    info[5] = n_rej
    info[6] = n_rhs
    info[7] = 0.0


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


@kernel(refcounts=False)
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


@kernel(nogil=True)
def run_rk4(m, t_final, dt, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit, max_steps, rp, ap, ref,
            refp, law, cp, store, sample, stages, record, dist, noise, quanta, vbuf, delay, y, ynew, ytmp, K, q,
            dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, vh, dzh, rec0, T, Y, V, TAU, REF, mp, MACC, WN,
            info) -> None:
    """Integrate the closed loop from t = 0 to t_final with classical RK4 at fixed step ``dt``.

    Records every ``rec_every`` steps (and at t_final); zero-order hold of the command every ``zoh_every``
    steps if > 0, each sample through ``sample`` (:func:`_sample`: measurement noise, quantisation, input delay);
    each record through ``store`` (:func:`_store` or :func:`_store_metrics`; see :func:`helpers`). A step whose
    stage leaves a barrier's feasible set is halved (down to ``dt_min``) and regrown: the funnel stage guard.
    ``rtol``, ``atol``, ``rec_dt`` and ``max_steps`` are unused (one signature for both entries).
    """
    # views without reference counts for the whole run (_jit.borrow: ~25 % of a PD step otherwise)
    rp, ap, refp, cp, dist, noise = borrow(rp), borrow(ap), borrow(refp), borrow(cp), borrow(dist), borrow(noise)
    quanta, vbuf, y, ynew, ytmp, K = borrow(quanta), borrow(vbuf), borrow(y), borrow(ynew), borrow(ytmp), borrow(K)
    q, dq, z, qd, dqd, ddqd = borrow(q), borrow(dq), borrow(z), borrow(qd), borrow(dqd), borrow(ddqd)
    v, tau, ddq, dz, Dw, ws = borrow(v), borrow(tau), borrow(ddq), borrow(dz), borrow(Dw), borrow(ws)
    vh, dzh, rec0, T, Y, V = borrow(vh), borrow(dzh), borrow(rec0), borrow(T), borrow(Y), borrow(V)
    TAU, REF, mp, MACC, WN, info = borrow(TAU), borrow(REF), borrow(mp), borrow(MACC), borrow(WN), borrow(info)
    ny = y.shape[0]
    metric = mp.shape[0] > 0  # metric mode: Y has one row, for the record waiting for its command
    n_rej = 0
    n_rhs = 0
    status = ST_OK
    cause = CAUSE_NONE
    t_stop = t_final
    hold = zoh_every > 0
    # Non-literal integers and local copies of the tableau: every helper is then compiled for one signature only
    # (Numba specialises a callee on each integer constant and on global, read-only arrays passed to it).
    i0 = np.int64(0)
    A4 = _RK4_A.copy()
    C4 = _RK4_C.copy()
    n4 = np.int64(A4.shape[0])
    c0 = _state_check(y, state_limit)
    if c0 != CAUSE_NONE:  # the initial state itself is out of bounds: report it at t = 0
        status = ST_DIVERGED
        cause = c0
        t_stop = 0.0
    if hold and status == ST_OK:
        st = sample(i0, 0.0, y, ynew, noise, quanta, delay, vbuf, m, ref, refp, law, cp, vh, dzh, q, dq, z, qd,
                     dqd, ddqd, v, ws)
        if st != _R_OK:
            status, cause = _fail_at(st, CAUSE_BARRIER_INITIAL)
            t_stop = 0.0
    st = record(i0, 0.0, y, m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF, mp, MACC, WN, q,
                 dq, z, qd, dqd, ddqd, v, tau, dz, ws, rec0)
    k = np.int64(1)
    if status == ST_OK and st != _R_OK:
        status, cause = _fail_at(st, CAUSE_BARRIER_INITIAL)
        t_stop = 0.0
    nsteps_total = round(t_final / dt) if status == ST_OK else 0
    # A record at the end of a step stores t and y at once; its reference, command and torque are taken from
    # stage 0 of the next step (evaluated at that very (t, y)), so recording costs no extra law evaluation.
    # ``pending`` is the record still waiting for them; a run that ends leaves it to an explicit _record.
    pending = np.int64(-1)
    step = 0
    for step in range(nsteps_total):
        t = step * dt
        if info[7] != 0.0:  # INFO_STOP: asked to stop (sim/interrupt.py)
            status = ST_INTERRUPTED
            t_stop = t
            break
        # guarded advance over [t, t + dt]: halve on a barrier violation, down to dt_min
        done = 0.0
        h = dt
        code = 0
        while dt - done > 1e-12 * dt:
            if h > dt - done:
                h = dt - done
            code = stages(t + done, h, y, K, ytmp, A4, C4, i0, n4, m, rp, ap, ref, refp, law, cp, dist, hold, vh,
                              dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
            n_rhs += 4
            if code == 0:
                if pending >= 0:  # stage 0 of the first successful (sub)step ran at the pending record
                    store(pending, T[pending], Y[0 if metric else pending], m, rec0, T, Y, V, TAU, REF, mp, MACC,
                          WN)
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
            st = sample(np.int64((step + 1) // zoh_every), (step + 1) * dt, y, ynew, noise, quanta, delay, vbuf, m,
                         ref, refp, law, cp, vh, dzh, q, dq, z, qd, dqd, ddqd, v, ws)
            if st != _R_OK:
                status, cause = _fail_at(st, CAUSE_BARRIER_SAMPLED)
                t_stop = (step + 1) * dt
                break
        if (step + 1) % rec_every == 0 or step + 1 == nsteps_total:
            T[k] = (step + 1) * dt
            row = 0 if metric else k
            for i in range(ny):
                Y[row, i] = y[i]
            pending = k
            k += 1
    n_steps = step + 1 if nsteps_total > 0 else 0
    if pending >= 0:  # the last record (or one whose next step never completed stage 0): evaluate it here
        row = 0 if metric else pending
        st = record(pending, T[pending], Y[row], m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF,
                     mp, MACC, WN, q, dq, z, qd, dqd, ddqd, v, tau, dz, ws, rec0)
        if st != _R_OK and status == ST_OK and not hold:
            status, cause = _fail_from_rhs(st)
            t_stop = T[pending]
    _finish(info, status, t_stop, cause, k, n_steps, n_rej, n_rhs)


@kernel(nogil=True)
def run_dopri5(m, t_final, dt, rtol, atol, rec_every, rec_dt, zoh_every, dt_min, state_limit, max_steps, rp, ap,
               ref, refp, law, cp, store, sample, stages, record, dist, noise, quanta, vbuf, delay, y, ynew, ytmp,
               K, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, vh, dzh, rec0, T, Y, V, TAU, REF, mp, MACC, WN,
               info) -> None:
    """Integrate the closed loop from t = 0 to t_final with Dormand-Prince 5(4) (FSAL, error control).

    ``dt`` is the first step; steps are chosen by error control alone (``rtol``, ``atol``), and records every
    ``rec_dt`` seconds come from the method's 4th-order continuous extension. A stage that leaves a barrier's
    feasible set halves the step (down to ``dt_min``). ``rec_every``, ``zoh_every``, ``noise``, ``quanta``,
    ``vbuf`` and ``delay`` are unused (one signature for both entries; simulate() refuses a sampled controller
    with dopri5). The disturbance ``dist`` applies. ``stages`` and ``record`` are unused too: this entry calls
    the inlined twins of :func:`_rk_stages` and :func:`_record` directly (see the module docstring).
    """
    # views without reference counts for the whole run (_jit.borrow: ~25 % of a PD step otherwise)
    rp, ap, refp, cp, dist, noise = borrow(rp), borrow(ap), borrow(refp), borrow(cp), borrow(dist), borrow(noise)
    quanta, vbuf, y, ynew, ytmp, K = borrow(quanta), borrow(vbuf), borrow(y), borrow(ynew), borrow(ytmp), borrow(K)
    q, dq, z, qd, dqd, ddqd = borrow(q), borrow(dq), borrow(z), borrow(qd), borrow(dqd), borrow(ddqd)
    v, tau, ddq, dz, Dw, ws = borrow(v), borrow(tau), borrow(ddq), borrow(dz), borrow(Dw), borrow(ws)
    vh, dzh, rec0, T, Y, V = borrow(vh), borrow(dzh), borrow(rec0), borrow(T), borrow(Y), borrow(V)
    TAU, REF, mp, MACC, WN, info = borrow(TAU), borrow(REF), borrow(mp), borrow(MACC), borrow(WN), borrow(info)
    ny = y.shape[0]
    nrec = T.shape[0]
    n_steps = 0
    n_rej = 0
    n_rhs = 0
    status = ST_OK
    cause = CAUSE_NONE
    t = 0.0
    t_stop = t_final
    hold = np.bool_(False)  # a non-literal boolean: helpers keep the one specialisation run_rk4 uses
    i0 = np.int64(0)
    i1 = np.int64(1)
    Adp = _DP_A.copy()
    Cdp = _DP_C.copy()
    n7 = np.int64(Adp.shape[0])
    c0 = _state_check(y, state_limit)
    if c0 != CAUSE_NONE:  # the initial state itself is out of bounds: report it at t = 0
        status = ST_DIVERGED
        cause = c0
        t_stop = 0.0
    st = _record_inlined(i0, 0.0, y, m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF, mp, MACC,
                         WN, q, dq, z, qd, dqd, ddqd, v, tau, dz, ws, rec0)
    k = np.int64(1)
    if status == ST_OK and st != _R_OK:
        status, cause = _fail_at(st, CAUSE_BARRIER_INITIAL)
        t_stop = 0.0
    h = dt
    if status == ST_OK:
        code = _rk_stages_inlined(t, 0.0, y, K, ytmp, Adp, Cdp, i0, i1, m, rp, ap, ref, refp, law, cp, dist, hold, vh,
                                  dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
        n_rhs += 1
        if code != 0:
            status, cause = _fail_from_rhs(code)
            t_stop = 0.0
    while status == ST_OK and k < nrec:
        if n_steps >= max_steps:
            status = ST_MAX_STEPS
            t_stop = t
            break
        if info[7] != 0.0:  # INFO_STOP: asked to stop (sim/interrupt.py)
            status = ST_INTERRUPTED
            t_stop = t
            break
        if h > t_final - t:
            h = t_final - t
        # stages 2..7 (stage 1 is K[0], from the last stage of the previous step: FSAL)
        code = _rk_stages_inlined(t, h, y, K, ytmp, Adp, Cdp, i1, n7, m, rp, ap, ref, refp, law, cp, dist, hold, vh,
                                  dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)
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
        nonfinite = not np.isfinite(err)
        if nonfinite:
            err = 1e10
        if err > 1.0:
            n_rej += 1
            h = h * max(0.2, 0.9 * err ** -0.2)
            if h < dt_min:  # a non-finite derivative at every step tried is a divergence, not stiffness
                status = ST_DIVERGED if nonfinite else ST_STEP_TOO_SMALL
                cause = CAUSE_NONFINITE_DERIVATIVE if nonfinite else CAUSE_ERROR_CONTROL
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
            st = _record_inlined(k, t_rec, ytmp, m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF, mp,
                          MACC, WN, q, dq, z, qd, dqd, ddqd, v, tau, dz, ws, rec0)
            k += 1
            if st != _R_OK:
                status, cause = _fail_from_rhs(st)
                t_stop = t_rec
                break
        for i in range(ny):
            y[i] = ynew[i]
            K[0, i] = K[6, i]
        t = t_new
        h *= 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
    _finish(info, status, t_stop, cause, k, n_steps, n_rej, n_rhs)


@kernel
def closed_loop_rhs(t, y, dy, m, rp, ap, ref, refp, law, cp, dist, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq,
                    dz, Dw, ws, ytmp, rec0) -> int:
    """dy = f(t, y) of the closed loop, for callers outside the driver (benchmarks, tests); allocates nothing.

    The scratch arrays are those of :func:`_rk_stages` (``ytmp`` of length ny, ``rec0`` of length 5m). Returns a
    code: 0 ok, 1 outside the funnel, 2 non-finite command, 3 singular mass matrix, 4 unknown law status.
    """
    A = np.zeros((1, 1))
    c = np.zeros(1)
    i0 = np.int64(0)
    return _rk_stages(t, 0.0, y, dy.reshape((1, y.shape[0])), ytmp, A, c, i0, i0 + 1, m, rp, ap, ref, refp, law,
                      cp, dist, hold, vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0)


_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_I8 = types.int64
_F8 = types.float64
#: ``store(k, t, y, m, rec0, T, Y, V, TAU, REF, mp, A, WN)``: :func:`_store` or :func:`_store_metrics`
STORE_SIGNATURE = types.void(_I8, _F8, _A1, _I8, _A1, _A1, _A2, _A2, _A2, _A2, _A1, _A2, _A2)
STORE_TYPE = types.FunctionType(STORE_SIGNATURE)
#: ``sample(j, t, y, ymeas, noise, quanta, delay, vbuf, m, ref, refp, law, cp, vh, dzh, q, dq, z, qd, dqd, ddqd,
#: vnew, ws) -> code``: :func:`_sample` or :func:`_no_sample`
SAMPLE_SIGNATURE = types.int64(_I8, _F8, _A1, _A1, _A2, _A1, _I8, _A2, _I8, REFERENCE_TYPE, _A1, LAW_TYPE, _A1,
                               *([_A1] * 10))
SAMPLE_TYPE = types.FunctionType(SAMPLE_SIGNATURE)
_B1 = types.boolean
#: ``stages(t, h, y, K, ytmp, A, c, s_first, ns, m, rp, ap, ref, refp, law, cp, dist, hold, vh, dzh, q, dq, z, qd,
#: dqd, ddqd, v, tau, ddq, dz, Dw, ws, rec0) -> code``: :func:`_rk_stages`
STAGES_SIGNATURE = types.int64(_F8, _F8, _A1, _A2, _A1, _A2, _A1, _I8, _I8, _I8, _A1, _A1, REFERENCE_TYPE, _A1,
                               LAW_TYPE, _A1, _A1, _B1, *([_A1] * 12), _A2, _A1, _A1)
STAGES_TYPE = types.FunctionType(STAGES_SIGNATURE)
#: ``record(k, t, y, m, ap, ref, refp, law, cp, hold, vh, dzh, store, T, Y, V, TAU, REF, mp, A, WN, q, dq, z, qd, dqd,
#: ddqd, v, tau, dz, ws, rec0) -> code``: :func:`_record`
RECORD_SIGNATURE = types.int64(_I8, _F8, _A1, _I8, _A1, REFERENCE_TYPE, _A1, LAW_TYPE, _A1, _B1, _A1, _A1, STORE_TYPE,
                               _A1, _A2, _A2, _A2, _A2, _A1, _A2, _A2, *([_A1] * 11))
RECORD_TYPE = types.FunctionType(RECORD_SIGNATURE)
#: the one signature both entries are compiled for: the law, the reference and the helpers (record store, ZOH
#: sampler, stage evaluator, record: :func:`helpers`) are first-class function arguments
RUN_SIGNATURE = types.void(_I8, _F8, _F8, _F8, _F8, _I8, _F8, _I8, _F8, _F8, _I8, _A1, _A1, REFERENCE_TYPE, _A1,
                           LAW_TYPE, _A1, STORE_TYPE, SAMPLE_TYPE, STAGES_TYPE, RECORD_TYPE, _A1, _A2, _A1, _A2, _I8,
                           *([_A1] * 3), _A2, *([_A1] * 10), _A2, *([_A1] * 4), _A1, _A2, _A2, _A2, _A2, _A1, _A2,
                           _A2, _A1)
ENTRIES = {"rk4": run_rk4, "dopri5": run_dopri5}
_HELPERS = {"store": (_store, STORE_SIGNATURE), "store_metrics": (_store_metrics, STORE_SIGNATURE),
            "sample": (_sample, SAMPLE_SIGNATURE), "no_sample": (_no_sample, SAMPLE_SIGNATURE),
            "stages": (_rk_stages, STAGES_SIGNATURE), "record": (_record, RECORD_SIGNATURE)}


def helpers(metric: bool, sampled: bool, *, compiled: bool = True) -> tuple[object, object, object, object]:
    """``(store, sample, stages, record)`` for a run: :func:`_store_metrics` in metric mode (else :func:`_store`),
    :func:`_sample` with zero-order hold (else :func:`_no_sample`), the stage evaluator :func:`_rk_stages` and
    the record :func:`_record`; compiled (or loaded from the cache) for their signatures on first use and locked,
    or with ``compiled=False`` their interpreted twins (a run with a Python law), which compile nothing.

    Why first-class functions: a helper the entries called directly would be compiled into both of them (and
    optimised again with each, since Numba links a callee's code into its caller's module), whether a run uses it
    or not; metric mode and the sampler were a quarter of the first simulate()'s compile time, and the stages and
    the record, called directly, another 10-15 %. Now a run compiles only the helpers it uses, once for both
    entries: a run with the other integrator compiles only that entry's own code. One indirect call per step and
    per record costs nothing measurable in rk4 (a 30 s PD run: 70.7 against 70.5 ms); the dopri5 entry calls the
    stages and the record directly, inlined (the module docstring), so for it ``stages``
    and ``record`` are passed but unused."""
    names = ("store_metrics" if metric else "store", "sample" if sampled else "no_sample", "stages", "record")
    if not compiled:
        return tuple(python_twin(_HELPERS[n][0]) for n in names)
    return tuple(_locked(n, *_HELPERS[n]) for n in names)


def compile_units(method: str, metric: bool, sampled: bool) -> list[tuple[object, object]]:
    """The ``(dispatcher, signature)`` pairs a run of ``method`` compiles (or loads) besides its law and reference:
    the entry and the helpers of :func:`helpers` (for :func:`spacerobot._compile_ahead.compile_ahead`)."""
    names = ("store_metrics" if metric else "store", "sample" if sampled else "no_sample", "stages", "record")
    return [(ENTRIES[method], RUN_SIGNATURE), *(_HELPERS[n] for n in names)]


def compiled_driver(method: str):
    """The entry of ``method`` ("rk4" or "dopri5"), compiled (or loaded from Numba's cache) once for
    :data:`RUN_SIGNATURE`, then locked.

    Locking (``disable_compile``) makes every later call convert its law and reference to their function types
    instead of compiling a new driver specialisation per law, so one cached driver serves built-in and user laws.
    """
    return _locked(method, ENTRIES[method], RUN_SIGNATURE)


def _locked(key: str, fn, sig):
    """``fn`` compiled (or loaded from the cache) for ``sig`` and locked, once per process (``overloads`` and
    ``signatures`` cost ~0.1 ms a call: asked only the first time)."""
    done = _LOCKED.get(key)
    if done is None:
        if sig.args not in fn.overloads:
            fn.compile(sig)
        fn.disable_compile()
        _LOCKED[key] = done = fast_function_argument(fn)
    return done


_LOCKED: dict[str, object] = {}  # entry or helper name -> the dispatcher, compiled and locked
