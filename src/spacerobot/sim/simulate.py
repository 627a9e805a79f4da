"""``simulate`` and ``simulate_batch``: validate a description, pack it, run the compiled driver.

Python objects only describe and assemble; the loop itself is :func:`spacerobot.sim.driver.run_rk4` or
:func:`~spacerobot.sim.driver.run_dopri5`, compiled once for every law.
"""

from __future__ import annotations

import inspect
import json
import os
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, overload

import numpy as np
from numba.core.dispatcher import Dispatcher

from .. import _memory
from .._compile_ahead import compile_ahead
from .._jit import fast_function_argument, python_twin
from .._validate import did_you_mean, short_repr, vector
from ..actuators import Actuator
from ..control.base import LAW_SIGNATURE, Controller
from ..environment import NO_ENVIRONMENT, Environment, samples_before
from ..errors import (
    ChatterWarning,
    ConfigError,
    InputDelayWarning,
    ResolutionWarning,
    SimulationError,
    UnknownKeywordError,
)
from ..model import Robot
from ..model.kernels import mass_matrix_into
from ..reference import REFERENCE_SIGNATURE, Reference, SumOfSines
from ..result import SimulationResult, read_only_fields, table_dict
from . import contract, driver, interrupt, streaming
from .chatter import chatter_reason
from .options import SolverOptions
from .status import STATUS_BY_CODE, Status
from .streaming import MetricsRequest, StreamedMetrics

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

@dataclass(frozen=True)
class _Plan:
    """Everything the driver needs for one run, validated and packed."""

    y0: np.ndarray
    m: int
    options: SolverOptions
    rp: np.ndarray
    ap: np.ndarray
    refp: np.ndarray
    ref: Any
    law: Any
    cp: np.ndarray
    env: tuple[Any, ...]
    nws: int
    nz: int
    shape_key: tuple[Any, ...]
    meta: dict[str, Any]
    state_labels: tuple[str, ...]


def _plan(
    robot: Robot,
    controller: Controller,
    reference: Reference | None,
    *,
    q0: Any,
    dq0: Any = None,
    z0: Any = None,
    actuator: Actuator | None = None,
    environment: Environment | None = None,
    meta: Mapping[str, Any] | None = None,
    with_meta: bool = True,
    metric: bool = False,
    **solver: Any,
) -> _Plan:
    if not isinstance(robot, Robot):
        raise ConfigError(f"robot must be a spacerobot.Robot, got {type(robot).__name__}")
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller must be a spacerobot controller, got {type(controller).__name__}")
    reference = SumOfSines.paper() if reference is None else reference
    if not isinstance(reference, Reference):
        raise ConfigError(f"reference must be a spacerobot reference, got {type(reference).__name__}")
    actuator = Actuator() if actuator is None else actuator
    if not isinstance(actuator, Actuator):
        raise ConfigError(f"actuator must be a spacerobot.Actuator, got {type(actuator).__name__}")
    unknown = sorted(set(solver) - set(SolverOptions.names()))
    if unknown:
        own = [n for n in inspect.signature(simulate).parameters if n != "solver"]
        raise UnknownKeywordError(f"simulate(): unknown keyword(s) {unknown}"
                                  f"{did_you_mean(unknown, own + list(SolverOptions.names()))}; its keywords are "
                                  f"{own} and the solver options {list(SolverOptions.names())}")
    opts = SolverOptions.from_keywords(**solver)
    environment = NO_ENVIRONMENT if environment is None else environment
    if not isinstance(environment, Environment):
        raise ConfigError(f"environment must be a spacerobot.Environment, got {type(environment).__name__}")
    if environment.needs_sampling and opts.sample_period is None:
        raise ConfigError("measurement noise and input delay act on a sampled controller: set sample_period "
                          "(rk4)")
    _resolution_warnings(environment, opts, reference)
    delay = environment.delay_samples
    if delay > 0 and opts.sample_period is not None and delay >= samples_before(opts.t_final, opts.sample_period):
        warnings.warn(f"the input delay of {delay} samples ({delay * opts.sample_period:g} s) is at least as long "
                      f"as the run (t_final = {opts.t_final:g} s): no command reaches the actuators before t_final, "
                      "and they apply zero torque until then", InputDelayWarning, stacklevel=3)
    m = robot.n_dof
    if opts.t_final > reference.duration_limit() * (1 + 1e-12):
        raise ConfigError(f"t_final = {opts.t_final} s runs past the end of the sampled reference "
                          f"({reference.duration_limit()} s)")
    parts = contract.controller_parts(controller, m, z0)
    if actuator.free_base and getattr(controller, "needs_base_actuation", False):
        raise ConfigError(f"{type(controller).__name__} needs the base attitude actuated; a free-floating base "
                          "(Actuator(free_base=True)) leaves it uncontrolled: use a joint-space law such as PD")
    chatter = chatter_reason(controller, actuator, opts.method)
    if chatter is not None:  # _plan <- simulate <- the caller
        warnings.warn(chatter, ChatterWarning, stacklevel=3)
    q0a = vector("q0", q0, m, broadcast=False)
    dq0a = np.zeros(m) if dq0 is None else vector("dq0", dq0, m, broadcast=False)
    _compile_first_use(controller, reference, opts, metric)
    law = contract.law_of(controller)
    contract.dry_run(controller, law, m, parts, q0a, dq0a)
    y0 = np.concatenate([q0a, dq0a, parts.z0]).astype(np.float64)
    info = _meta(robot, controller, reference, actuator, environment, opts, q0a, dq0a, z0, meta) if with_meta else {}
    n_samples = 0 if opts.sample_period is None else round(opts.t_final / opts.sample_period) + 1
    return _Plan(
        y0=y0, m=m, options=opts, rp=np.array(robot.packed), ap=actuator.pack(m), refp=reference.pack(m),
        ref=fast_function_argument(type(reference).kernel),
        law=(fast_function_argument(law) if isinstance(law, Dispatcher)
             else contract.guarded_python_law(controller, law)),
        cp=parts.cp, env=environment.pack(m, n_samples), nws=parts.nws,
        nz=parts.nz, shape_key=(m, type(controller), parts.nz, opts.n_records, opts.t_final, opts.dt, opts.method,
                                opts.record_dt, opts.sample_period),
        meta=info, state_labels=parts.labels,
    )


_FIRST_USE_DONE: set[tuple[Any, ...]] = set()  # (law, reference kernel, method, metric, sampled) seen


def compile_units(controller: Controller, reference: Reference | None = None, *, method: str = "rk4",
                  metric: bool = False, sampled: bool = False) -> list[tuple[Any, Any]]:
    """The ``(compiled function, signature)`` pairs a run compiles (or loads from Numba's cache) on first use in
    a process: the controller's law, the reference's kernel, the driver's entry for ``method`` and its helpers
    (``metric``: metric mode; ``sampled``: a ``sample_period``). Empty for a law in plain Python (it runs the
    interpreted driver). For :func:`spacerobot._compile_ahead.compile_ahead` over several runs at once."""
    law = contract.declared_law(controller)
    if not isinstance(law, Dispatcher):
        return []
    ref = SumOfSines.paper() if reference is None else reference
    return [(law, LAW_SIGNATURE), (type(ref).kernel, REFERENCE_SIGNATURE),
            *driver.compile_units(method, metric, sampled)]


def _compile_first_use(controller: Controller, reference: Reference, opts: SolverOptions, metric: bool) -> None:
    """Before the first run of this combination in this process: compile what is missing from Numba's cache on
    two cores (:mod:`spacerobot._compile_ahead`); the ordinary path then loads it. Once per combination."""
    key = (contract.declared_law(controller), type(reference).kernel, opts.method, metric, opts.zoh_every > 0)
    if key in _FIRST_USE_DONE:
        return
    _FIRST_USE_DONE.add(key)
    compile_ahead(compile_units(controller, reference, method=opts.method, metric=metric,
                                sampled=opts.zoh_every > 0))


def _resolution_warnings(environment: Environment, opts: SolverOptions, reference: Reference) -> None:
    """Warn (:class:`~spacerobot.errors.ResolutionWarning`) when the time grid cannot resolve the set-up: a
    disturbance or a sum-of-sines reference with a term faster than rk4's step follows (w dt > 1)."""
    sources = [("disturbance", environment.disturbance)]
    if isinstance(reference, SumOfSines):  # the reference aliased silently where a disturbance warned
        sources.append(("reference", reference))
    for what, d in sources:
        if d is None or opts.method != "rk4" or not d.frequency.size or not np.any(d.amplitude != 0.0):
            continue
        w = float(np.max(np.abs(d.frequency[d.amplitude != 0.0])))
        if w * opts.dt > 1.0:  # fewer than 2 pi steps per period: rk4 samples the term, it does not follow it
            warnings.warn(f"the {what} has a term at {w:g} rad/s ({w / (2 * np.pi):g} Hz), faster than rk4's "
                          f"step dt = {opts.dt:g} s resolves ({2 * np.pi / (w * opts.dt):.2g} steps per period, "
                          "fewer than 2 pi): it aliases; use a smaller dt (below 1/omega) or dopri5",
                          ResolutionWarning, stacklevel=4)
    sp = opts.sample_period
    if sp is not None and sp >= opts.t_final * (1 - 1e-12):
        warnings.warn(f"sample_period = {sp:g} s is at least as long as the run (t_final = {opts.t_final:g} s): the "
                      "controller samples once, at t = 0, and holds that command throughout", ResolutionWarning,
                      stacklevel=4)


#: the keys of a result's meta under which simulate() records the run's inputs (a caller's meta may not use them;
#: replay_inputs reads them back)
RECORDED_META = frozenset({"robot", "controller", "reference", "actuator", "environment", "settings"})


def _meta(robot: Robot, controller: Controller, reference: Reference, actuator: Actuator,
          environment: Environment, opts: SolverOptions, q0a: np.ndarray, dq0a: np.ndarray, z0: Any,
          meta: Mapping[str, Any] | None) -> dict[str, Any]:
    """The result's ``meta``: every input as plain data (a run in metric mode needs none of it)."""
    info = {
        "robot": robot.to_dict(),
        "controller": controller.to_dict(),
        "reference": reference.to_dict(),
        "actuator": actuator.to_dict(),
        "settings": {"t_final": opts.t_final, "dt": opts.dt, "method": opts.method, "rtol": opts.rtol,
                     "atol": opts.atol, "record_dt": opts.record_dt, "sample_period": opts.sample_period,
                     "dt_min": opts.dt_min, "state_limit": opts.state_limit, "q0": q0a.tolist(),
                     "dq0": dq0a.tolist()},
    }
    # recorded only when not the default, so that a run's record is what it was before they were (replay_inputs)
    if opts.max_steps != SolverOptions.__dataclass_fields__["max_steps"].default:
        info["settings"]["max_steps"] = opts.max_steps
    if z0 is not None:
        info["settings"]["z0"] = np.asarray(z0, dtype=np.float64).ravel().tolist()
    if environment is not NO_ENVIRONMENT:
        info["environment"] = environment.to_dict()
    if meta is not None:
        if not isinstance(meta, Mapping):
            raise ConfigError(f"meta must be a dict (of JSON data), got {type(meta).__name__}")
        taken = sorted(set(meta) & RECORDED_META)
        if taken:  # they would replace the record of the inputs (replay_inputs, disturbance_torque read it)
            raise ConfigError(f"meta key(s) {taken} are the ones simulate() records the run's inputs under (robot, "
                              "controller, reference, actuator, environment, settings): use other names")
        try:  # checked now, not by save() after a long run: the result file stores meta as JSON
            json.dumps(dict(meta))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"meta must hold JSON data (numbers, strings, lists, dicts with string keys; a NumPy "
                              f"value as .tolist() or .item()), as a saved result stores it: {exc}") from None
        info.update(meta)
    return info


_NO_METRICS = (np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0)))  # never written: the driver's recording mode


def _run(plan: _Plan, T: np.ndarray, Y: np.ndarray, V: np.ndarray, TAU: np.ndarray, REF: np.ndarray,
         info: np.ndarray, mp: np.ndarray = _NO_METRICS[0], MACC: np.ndarray = _NO_METRICS[1],
         WN: np.ndarray = _NO_METRICS[2]) -> None:
    """One run of the driver into preallocated outputs (compiled; or interpreted when the law is Python);
    ``mp``, ``MACC``, ``WN``: metric mode (sim/driver.py, sim/streaming.py)."""
    o = plan.options
    compiled = isinstance(plan.law, Dispatcher)
    entry = driver.compiled_driver(o.method) if compiled else python_twin(driver.ENTRIES[o.method])
    helpers = driver.helpers(mp.shape[0] > 0, o.zoh_every > 0, compiled=compiled)
    args = (plan.m, o.t_final, o.dt, o.rtol, o.atol, o.rec_every, o.record_dt, o.zoh_every, o.dt_min,
            o.state_limit, o.max_steps, plan.rp, plan.ap, plan.ref, plan.refp, plan.law, plan.cp, *helpers, *plan.env,
            *driver.workspace(plan.y0, plan.m, plan.nws), T, Y, V, TAU, REF, mp, MACC, WN, info)
    try:  # a compiled run holds the main thread where Ctrl-C cannot reach it: sim/interrupt.py stops it then
        if compiled and interrupt.python_handles_sigint():
            interrupt.call_stoppable(entry, args, info, long=interrupt.worth_a_thread(o.method, o.t_final / o.dt))
        else:
            entry(*args)
    except interrupt.RunRaised as carried:  # the compiled call raised: only a law does (Numba's raise)
        raise _law_raised(carried.__cause__) from carried.__cause__
    except ConfigError:
        raise
    except Exception as exc:  # off the main thread nothing else can raise from the compiled call
        if not compiled or interrupt.python_handles_sigint():
            raise  # a package bug in the interpreted twin, or a signal handler's own exception
        raise _law_raised(exc) from exc
    if int(info[0]) == driver.ST_INTERRUPTED:  # stopped on request (simulate_batch's threads after a Ctrl-C)
        raise KeyboardInterrupt("the run was stopped before t_final")


def _law_raised(exc: BaseException | None) -> ConfigError:
    text = " ".join(str(exc).split())[:300]
    return ConfigError(f"the controller's compiled law raised {type(exc).__name__} during the run: {text}")


def _singular_mass_hint(rp: np.ndarray, q: np.ndarray, t: float) -> str:
    """What a lost positive definiteness means, judged at the last recorded state: there D(q) is fine when the
    state ran away inside a step (an unstable step: a 50-link arm at dt = 1e-4 reached angles of 1e15 within one),
    or not, when the robot itself is singular to rounding."""
    D = np.zeros((q.shape[0], q.shape[0]))
    mass_matrix_into(rp, np.ascontiguousarray(q), D)
    if np.all(np.isfinite(D)) and np.linalg.eigvalsh(D).min() > 0.0:
        return (f"; it is positive definite at the last record (t = {t:.6g} s): the state ran away within a step, "
                "typically a step too large for this loop (a numerical instability): try a smaller dt, or dopri5")
    return (f"; it is not positive definite at the last record (t = {t:.6g} s) either: the robot's parameters "
            "make it singular to rounding there")


def _message(status: int, cause: int, t_stop: float) -> str:
    if status == driver.ST_OK:
        return ""
    why = driver.CAUSE_TEXT[cause] or _STATUS_TEXT.get(status, "")
    return f"{STATUS_BY_CODE[status]} at t = {t_stop:.6g} s" + (f": {why}" if why else "")


#: what a stop that carries no cause of its own means
_STATUS_TEXT = {driver.ST_MAX_STEPS: "dopri5 took max_steps steps before t_final (raise max_steps, or loosen rtol "
                                     "and atol)"}


def _result(plan: _Plan, T, Y, V, TAU, REF, info, raise_on_failure: bool) -> SimulationResult:
    status, t_stop, cause, k = int(info[0]), float(info[1]), int(info[2]), int(info[3])
    m = plan.m
    msg = _message(status, cause, t_stop)
    _, noise, quanta, _, _ = plan.env
    if cause == driver.CAUSE_SINGULAR_MASS and k >= 1:
        msg += _singular_mass_hint(plan.rp, Y[k - 1, :m], float(T[k - 1]))
    if cause == driver.CAUSE_BARRIER_SAMPLED and (noise.shape[0] > 0 or quanta.shape[0] > 0):
        msg += ("; it saw the measured state, with noise or quantisation: the true error (res.e) may still be "
                "inside the funnel")
    if status != driver.ST_OK and raise_on_failure:
        raise SimulationError(msg)
    return SimulationResult(
        t=T[:k].copy(), q=Y[:k, :m].copy(), dq=Y[:k, m : 2 * m].copy(), z=Y[:k, 2 * m :].copy(),
        qd=REF[:k, :m].copy(), dqd=REF[:k, m : 2 * m].copy(), ddqd=REF[:k, 2 * m :].copy(),
        v=V[:k].copy(), tau=TAU[:k].copy(), status=STATUS_BY_CODE[status],
        status_time=t_stop if status != driver.ST_OK else plan.options.t_final, message=msg,
        stats={"n_steps": int(info[4]), "n_rejected": int(info[5]), "n_rhs": int(info[6])},
        meta=plan.meta, state_labels=plan.state_labels,
    )


def _recording_bytes(plan: _Plan, runs: int = 1, copies: int = 2) -> int:
    """Bytes of ``runs`` recorded runs of ``plan``: T, Y, V, TAU, REF ``copies`` times (the outputs and the
    result's copies; a batch that keeps its results stacks them once more)."""
    return runs * copies * 8 * plan.options.n_records * (1 + plan.y0.shape[0] + 5 * plan.m)


def _require_memory(plan: _Plan, runs: int = 1, copies: int = 2) -> None:
    need = _recording_bytes(plan, runs, copies)
    if need >= _memory.SMALL:  # the message only when it may be needed (simulate's per-call cost)
        _memory.require(need, *_recording_words(plan, runs))


def _recording_words(plan: _Plan, runs: int = 1) -> tuple[str, str]:
    o = plan.options
    what = (f"recording {o.n_records:,} samples of {plan.y0.shape[0]} states (t_final = {o.t_final:g} s every "
            f"record_dt = {o.record_dt:g} s)" + (f" for each of {runs:,} runs" if runs > 1 else ""))
    advice = ("raise record_dt, shorten t_final, or compute the metrics in the loop (simulate_metrics), which keeps "
              "no trajectory")
    return what, advice


def _outputs(plan: _Plan) -> tuple[np.ndarray, ...]:
    """The run's preallocated outputs; a size the machine cannot give is refused before the run starts."""
    _require_memory(plan)
    try:
        return _allocate_outputs(plan)
    except MemoryError:  # less than the system said (a ulimit, another process): the same line
        what, advice = _recording_words(plan)
        raise ConfigError(f"{what} would need about {_memory.gib(_recording_bytes(plan))} of memory, more than "
                          f"this process can allocate; {advice}") from None


def _allocate_outputs(plan: _Plan) -> tuple[np.ndarray, ...]:
    n, m = plan.options.n_records, plan.m
    return (np.zeros(n), np.zeros((n, plan.y0.shape[0])), np.zeros((n, m)), np.zeros((n, m)),
            np.zeros((n, 3 * m)), np.zeros(8))


@overload
def simulate(robot: Robot, controller: Controller, reference: Reference | None = None, *, q0: Any, dq0: Any = None,
             z0: Any = None, actuator: Actuator | None = None, environment: Environment | None = None,
             raise_on_failure: bool = False, meta: Mapping[str, Any] | None = None, metrics: None = None,
             **solver: Any) -> SimulationResult: ...


@overload
def simulate(robot: Robot, controller: Controller, reference: Reference | None = None, *, q0: Any, dq0: Any = None,
             z0: Any = None, actuator: Actuator | None = None, environment: Environment | None = None,
             raise_on_failure: bool = False, meta: Mapping[str, Any] | None = None,
             metrics: MetricsRequest | bool, **solver: Any) -> StreamedMetrics: ...


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference | None = None,
    *,
    q0: Any,
    dq0: Any = None,
    z0: Any = None,
    actuator: Actuator | None = None,
    environment: Environment | None = None,
    raise_on_failure: bool = False,
    meta: Mapping[str, Any] | None = None,
    metrics: MetricsRequest | bool | None = None,
    **solver: Any,
) -> SimulationResult | StreamedMetrics:
    """Simulate the closed loop ``robot`` + ``actuator`` + ``controller`` tracking ``reference``.

    Args:
        robot: the plant (the controller may carry its own, different, nominal robot).
        controller: any :class:`~spacerobot.control.base.Controller` (PD, SMC, MBFT, NNFT, PNN, OpenLoop or a
            user's). A controller whose ``law`` is a plain Python function runs interpreted (prototyping; about
            10^2 times slower, same trajectory to rounding).
        reference: q_d(t); default the paper's ``q_d = sin t``.
        q0, dq0: initial state [rad, rad/s] (dq0 defaults to rest); z0: controller state (default its own).
        actuator: dead zone and limits (default ideal: tau = v).
        environment: external disturbance torques, measurement noise and the controller's input delay
            (:class:`~spacerobot.environment.Environment`; default none). Noise and delay need ``sample_period``.
        raise_on_failure: raise SimulationError instead of returning a non-"ok" status.
        meta: extra entries for the result's ``meta`` (e.g. the scenario it came from).
        metrics: a :class:`~spacerobot.sim.streaming.MetricsRequest` (or True for the default one): compute
            the metrics in the compiled loop and return them instead of the trajectory (see
            :func:`simulate_metrics`; ``meta`` is then unused).
        **solver: the :class:`~spacerobot.sim.options.SolverOptions` keywords: ``t_final`` [s] (required),
            ``dt`` [s], ``method`` ("rk4" or "dopri5"), ``rtol``, ``atol``, ``record_dt`` [s],
            ``sample_period`` [s], ``dt_min`` [s], ``state_limit``, ``max_steps``; see its docstring for the
            defaults and what each does. An unknown keyword raises ConfigError.

    Returns:
        A :class:`~spacerobot.result.SimulationResult`; a run that diverges or leaves the funnel stops there
        and says when and why in ``status`` (a :class:`~spacerobot.sim.status.Status`), ``status_time`` and
        ``message``. With ``metrics``: a :class:`~spacerobot.sim.streaming.StreamedMetrics`.

    Ctrl-C (KeyboardInterrupt) stops a run within one step and propagates; no partial result is returned
    (sim/interrupt.py).
    """
    if metrics is not None and metrics is not False:
        request = MetricsRequest() if metrics is True else metrics
        if not isinstance(request, MetricsRequest):
            raise ConfigError(f"metrics must be a MetricsRequest, True or None, got {type(metrics).__name__}")
        plan = _plan(robot, controller, reference, q0=q0, dq0=dq0, z0=z0, actuator=actuator,
                     environment=environment, with_meta=False, metric=True, **solver)
        funnel = request.funnel_for(controller)
        mp = streaming.metric_parameters(funnel, plan.m, plan.state_labels, plan.nz, request.initial_window)
        out = streaming.buffers(mp, plan.m, plan.y0.shape[0], plan.options.n_records)
        _run(plan, *out)
        info = out[5]
        msg = _message(int(info[0]), int(info[2]), float(info[1]))
        if int(info[0]) != driver.ST_OK and raise_on_failure:
            raise SimulationError(msg)
        return streaming.finish(request, funnel, out, t_final=plan.options.t_final,
                                controller=str(type(controller).type_name), message=msg)
    plan = _plan(robot, controller, reference, q0=q0, dq0=dq0, z0=z0, actuator=actuator, environment=environment,
                 meta=meta, **solver)
    out = _outputs(plan)
    _run(plan, *out)
    return _result(plan, *out, raise_on_failure)


def simulate_metrics(
    robot: Robot,
    controller: Controller,
    reference: Reference | None = None,
    *,
    funnel: Any = None,
    initial_window: float = 2.0,
    period: float = 2 * np.pi,
    run: str = "run",
    **kwargs: Any,
) -> StreamedMetrics:
    """Simulate the closed loop and return only its metrics, computed inside the compiled loop.

    The same as ``compute_metrics(simulate(...), run=run, funnel=..., initial_window=..., period=...)`` (the
    definitions and units of :mod:`spacerobot.metrics`, on the record grid ``record_dt``; equal to rounding,
    see :mod:`spacerobot.sim.streaming`), without storing the trajectory: a run costs its simulation only.

    Args:
        robot, controller, reference, **kwargs: as for :func:`simulate` (``q0`` [rad], ``dq0`` [rad/s],
            ``actuator``, ``environment``, ``raise_on_failure`` and the solver options).
        funnel: the funnel the error is checked against [rad] (default: the controller's own, else the paper's).
        initial_window: length of the "initial stage" for ``peak_torque_initial`` [s].
        period: the reference's period for ``weight_period_change`` [s] (2 pi for q_d = sin t).
        run: the run's name in the result.

    Returns:
        A :class:`~spacerobot.sim.streaming.StreamedMetrics`: a :class:`~spacerobot.metrics.RunMetrics` with the
        simulator's ``message`` and step counts (``stats``).
    """
    request = MetricsRequest(funnel=funnel, initial_window=initial_window, period=period, run=run)
    return simulate(robot, controller, reference, metrics=request, **kwargs)


#: read-only in a BatchResult
_BATCH_ARRAYS = ("t", "q", "dq", "z", "qd", "dqd", "ddqd", "v", "tau", "status_time", "n_recorded")


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Stacked results of :func:`simulate_batch`: arrays have a leading run axis.

    Every run shares the record grid ``t``. Rows after a run stopped (``n_recorded[r]`` says how many rows are
    real) are NaN in every array, so a run that diverged never looks like perfect tracking; its ``status`` and
    ``status_time`` say when and why it stopped.

    Every array is read-only, as in :class:`SimulationResult` (a read-only view: nothing is copied).
    ``state_labels`` names the columns of ``z`` (as :attr:`SimulationResult.state_labels`; kept also with
    ``keep_results=False``). ``dqd`` and ``ddqd`` are NaN in a batch built by hand without them.
    """

    t: np.ndarray  #: (N,) common record times [s]
    q: np.ndarray  #: (R, N, m) [rad]
    dq: np.ndarray  #: (R, N, m) [rad/s]
    z: np.ndarray  #: (R, N, nz) controller states
    qd: np.ndarray  #: (R, N, m) [rad]
    v: np.ndarray  #: (R, N, m) commands [N m]
    tau: np.ndarray  #: (R, N, m) actuator torques [N m] (a disturbance acts besides them)
    status: tuple[Status, ...]
    status_time: np.ndarray  #: (R,) when each run stopped [s] (t_final if it completed)
    n_recorded: np.ndarray  #: (R,) how many rows of each run are real records
    results: tuple[SimulationResult, ...]
    dqd: np.ndarray | None = None  #: (R, N, m) reference rates [rad/s]
    ddqd: np.ndarray | None = None  #: (R, N, m) reference accelerations [rad/s^2]
    state_labels: tuple[str, ...] = ()  #: names of the nz controller states (default z0, z1, ...)

    def __post_init__(self) -> None:
        for k in ("dqd", "ddqd"):
            if getattr(self, k) is None:
                object.__setattr__(self, k, np.full(np.shape(self.qd), np.nan))
        object.__setattr__(self, "state_labels", tuple(self.state_labels))
        read_only_fields(self, _BATCH_ARRAYS)
        object.__setattr__(self, "status", tuple(self.status))
        object.__setattr__(self, "results", tuple(self.results))

    def __len__(self) -> int:
        return self.q.shape[0]

    def __getitem__(self, i: int) -> SimulationResult:
        """Run i as a full :class:`SimulationResult` (needs ``keep_results=True``)."""
        if not self.results:
            raise ConfigError("this batch was run with keep_results=False; use its stacked arrays or to_dataframe()")
        try:
            return self.results[i]
        except IndexError:  # still an IndexError (iteration relies on it), saying which runs there are
            raise IndexError(f"run {i} of a batch of {len(self.results)} runs (0 to {len(self.results) - 1}, or "
                             "negative from the end)") from None
        except TypeError:
            raise TypeError(f"a batch is indexed by a run number (an int), got {type(i).__name__}") from None

    @property
    def e(self) -> np.ndarray:
        """Tracking errors q - q_d [rad], (R, N, m) (read-only)."""
        e = self.q - self.qd
        e.setflags(write=False)
        return e

    @property
    def de(self) -> np.ndarray:
        """Error rates dq - dq_d [rad/s], (R, N, m) (read-only)."""
        de = self.dq - self.dqd
        de.setflags(write=False)
        return de

    def to_dataframe(self) -> pd.DataFrame:
        """A long table: one row per (run, record) that was really recorded, columns ``run`` and ``status``
        besides the columns of :meth:`SimulationResult.to_dataframe`, in its order: ``t``, then ``q_*``, ``dq_*``,
        ``qd_*``, ``dqd_*``, ``ddqd_*``, ``e_*``, ``de_*``, ``v_*``, ``tau_*`` per coordinate (base, joint1, ...)
        [rad, rad/s, rad, rad/s, rad/s^2, rad, rad/s, N m, N m], then one column per controller state, named by
        :attr:`state_labels`. Run r's rows (without ``run`` and ``status``) are ``self[r].to_dataframe()``."""
        import pandas as pd

        signals = {"q": self.q, "dq": self.dq, "qd": self.qd, "dqd": self.dqd, "ddqd": self.ddqd, "e": self.e,
                   "de": self.de, "v": self.v, "tau": self.tau}
        frames = []
        for r in range(len(self)):
            k = int(self.n_recorded[r])
            cols: dict[str, Any] = {"run": np.full(k, r)}
            cols.update(table_dict(self.t[:k], {key: arr[r, :k] for key, arr in signals.items()}, self.z[r, :k],
                                   self.state_labels))
            df = pd.DataFrame(cols)
            df.insert(2, "status", [str(self.status[r])] * k)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)


def simulate_batch(variants: Sequence[Mapping[str, Any]], *, keep_results: bool = True, workers: int | None = None,
                   **common: Any) -> BatchResult:
    """Run many variants of one closed loop in parallel across the cores.

    ``common`` holds the :func:`simulate` arguments shared by every run (including ``robot``,
    ``controller`` and ``reference`` by name); each entry of ``variants`` overrides some of them (e.g.
    ``{"q0": ...}``, ``{"robot": ...}``, ``{"controller": PD(...)}``). Every run must use the same controller
    type, number of coordinates and time grid. ``keep_results=False`` skips building per-run result objects.

    Runs go to a pool of ``workers`` threads (default: one per core); the compiled driver releases the GIL, so
    they run truly in parallel, each exactly as :func:`simulate` would run it (bit for bit). Ctrl-C stops the
    running ones within a step, starts no other and propagates (KeyboardInterrupt).
    """
    if isinstance(variants, Mapping) or not isinstance(variants, Sequence) or len(variants) == 0:
        raise ConfigError("variants must be a non-empty list of dicts of simulate() arguments")
    if workers is not None and (isinstance(workers, bool | np.bool_) or not isinstance(workers, int | np.integer)
                                or workers < 1):
        raise ConfigError(f"workers must be a positive integer or None (one thread per core), got {workers!r}")
    allowed = {"robot", "controller", "reference", "q0", "dq0", "z0", "actuator", "environment", "meta",
               *SolverOptions.names()}
    unknown = sorted(set(common) - allowed)
    if unknown:
        raise UnknownKeywordError(f"unknown simulate_batch argument(s) {unknown}"
                                  f"{did_you_mean(unknown, sorted(allowed))}; the arguments are {sorted(allowed)}")
    plans = []
    for i, var in enumerate(variants):
        if not isinstance(var, Mapping):
            raise ConfigError(f"variant {i} must be a dict of simulate() arguments (e.g. {{'q0': [...]}}), got "
                              f"{type(var).__name__} {short_repr(var)}")
        bad = sorted(set(var) - allowed)
        if bad:
            raise UnknownKeywordError(f"variant {i}: unknown argument(s) {bad}{did_you_mean(bad, sorted(allowed))}")
        kw = {**common, **var}
        try:
            robot = kw.pop("robot")
            controller = kw.pop("controller")
        except KeyError as exc:
            raise ConfigError(f"variant {i}: {exc.args[0]} is required") from None
        if "q0" not in kw:
            raise ConfigError(f"variant {i}: q0 is required (in the variant or as a common argument)")
        reference = kw.pop("reference", None)
        try:
            plans.append(_plan(robot, controller, reference, **kw))
        except ConfigError as exc:
            raise ConfigError(f"variant {i}: {exc}") from None
    p0 = plans[0]
    for i, p in enumerate(plans[1:], 1):
        if p.shape_key != p0.shape_key:
            raise ConfigError(f"variant {i} differs from variant 0 in controller type, size or time grid; "
                              "a batch shares those")
        if p.state_labels != p0.state_labels:
            raise ConfigError(f"variant {i} labels its controller states {list(p.state_labels)}, variant 0 "
                              f"{list(p0.state_labels)}; a batch shares one set of state labels")
    R = len(plans)
    # every run's outputs, the batch's stacked arrays and, kept, the results' copies (each run is checked alone too)
    _require_memory(p0, R, copies=3 if keep_results else 2)
    outs = [_outputs(p) for p in plans]
    _run(plans[0], *outs[0])  # compiles (or loads) the driver and the law once, before any thread starts
    n_workers = max(1, min(os.cpu_count() or 1, R - 1) if workers is None else int(workers))
    if R > 1:
        if n_workers == 1 or not isinstance(p0.law, Dispatcher):  # an interpreted law holds the GIL anyway
            for p, o in zip(plans[1:], outs[1:], strict=True):
                _run(p, *o)
        else:
            pool = ThreadPoolExecutor(max_workers=n_workers)
            try:
                list(pool.map(lambda po: _run(po[0], *po[1]), zip(plans[1:], outs[1:], strict=True)))
            except BaseException:  # Ctrl-C (or a run that raised): stop the running ones, start no other
                interrupt.request_stop(o[5] for o in outs)
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
    results = tuple(_result(p, *o, False) for p, o in zip(plans, outs, strict=True)) if keep_results else ()
    m, nrec = p0.m, p0.options.n_records
    ny = p0.y0.shape[0]
    T, Y, V, TAU, REF = (np.full((R, *shape), np.nan) for shape in ((nrec,), (nrec, ny), (nrec, m), (nrec, m),
                                                                    (nrec, 3 * m)))
    INFO = np.stack([o[5] for o in outs])
    for r, o in enumerate(outs):
        k = int(INFO[r, 3])
        for dst, src in zip((T, Y, V, TAU, REF), o[:5], strict=True):
            dst[r, :k] = src[:k]
    t_grid = p0.options.record_times()  # the planned grid: every run recorded a prefix of it
    return BatchResult(
        t=t_grid, q=Y[:, :, :m], dq=Y[:, :, m : 2 * m], z=Y[:, :, 2 * m :], qd=REF[:, :, :m], v=V, tau=TAU,
        status=tuple(STATUS_BY_CODE[int(s)] for s in INFO[:, 0]), status_time=INFO[:, 1].copy(),
        n_recorded=INFO[:, 3].astype(int), results=results, dqd=REF[:, :, m : 2 * m], ddqd=REF[:, :, 2 * m :],
        state_labels=p0.state_labels,
    )
