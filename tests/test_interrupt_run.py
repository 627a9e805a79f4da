"""Ctrl-C during a compiled run stops it within a step (sim/interrupt.py), in simulate(), simulate_batch() and
`spacerobot run` (tests/test_interrupt.py), instead of waiting for t_final.

The driver polls ``info[INFO_STOP]`` at every step; a long run executes in a helper thread so that the main thread
can take the signal. Negative control: the same run kept in the calling thread (the previous behaviour) takes
the signal only when the run has ended, and the timing check tells the two apart.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.sim import driver, interrupt

sim = importlib.import_module("spacerobot.sim.simulate")  # the module (the package exports its simulate())


pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

SC = scenarios.load_shipped("pd")
LONG_RK4 = {"t_final": 600.0, "dt": 1e-4, "record_dt": 1.0}  # 6e6 steps: tens of seconds if it ran to the end


@contextmanager
def sigint_after(delay: float) -> Iterator[None]:
    """SIGINT to this process ``delay`` s from now (Python's default handler in the main thread meanwhile)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        yield
    finally:
        timer.join()  # the signal is never left to arrive after the block
        signal.signal(signal.SIGINT, previous)


def interrupted_after(call: Callable[[], object], delay: float) -> float:
    """Seconds from the start of ``call()`` until it raised KeyboardInterrupt (SIGINT sent after ``delay`` s)."""
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), sigint_after(delay):
        call()
        time.sleep(5.0)  # a signal handled only after the call still lands in this block
    return time.perf_counter() - t0


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    SC.simulate(t_final=0.01, dt=1e-4)
    SC.simulate(t_final=0.01, method="dopri5", rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_the_driver_stops_at_the_step_its_stop_slot_is_set(method):
    tolerances = {"rtol": 1e-6, "atol": 1e-8} if method == "dopri5" else {}
    plan = sim._plan(SC.robot, SC.controller, SC.reference, q0=SC.q0, actuator=SC.actuator, t_final=1.0, dt=1e-3,
                     method=method, **tolerances)
    out = sim._outputs(plan)
    info = out[5]
    info[driver.INFO_STOP] = 1.0
    with pytest.raises(KeyboardInterrupt):
        sim._run(plan, *out)
    assert int(info[0]) == driver.ST_INTERRUPTED and info[1] == 0.0 and int(info[4]) <= 1
    assert info[driver.INFO_STOP] == 0.0  # reset for the next call
    sim._run(plan, *out)  # the negative control: unset, the same call runs to t_final
    assert int(info[0]) == driver.ST_OK and info[1] == 1.0 and int(info[3]) == plan.options.n_records


@pytest.mark.parametrize("solver", [LONG_RK4, {"t_final": 3000.0, "method": "dopri5", "rtol": 1e-11,
                                                "atol": 1e-13, "record_dt": 1.0}], ids=["rk4", "dopri5"])
def test_ctrl_c_stops_a_long_compiled_simulate_within_a_fraction_of_a_second(solver):
    waited = interrupted_after(lambda: SC.simulate(**solver), 0.3)
    assert waited < 1.5, f"KeyboardInterrupt {waited:.2f} s after the start (SIGINT at 0.3 s)"


@contextmanager
def another_wakeup_fd() -> Iterator[None]:
    """A wakeup fd of someone else's (as an asyncio loop sets one) for the duration: the helper thread's case."""
    r, w = os.pipe()
    os.set_blocking(w, False)
    previous = signal.set_wakeup_fd(w)
    try:
        yield
    finally:
        signal.set_wakeup_fd(previous)
        os.close(r)
        os.close(w)


@pytest.mark.parametrize("way", ["wakeup-fd", "helper-thread", "negative-control-no-mechanism"])
def test_the_signal_stops_the_run_mid_way_and_without_the_mechanism_it_goes_to_t_final(way, monkeypatch):
    """The wakeup fd (no other set) and the helper thread (another wakeup fd set) both stop the run mid-way; the
    negative control calls the driver as before the change: the signal waits for the run's end."""
    if way.startswith("negative"):
        monkeypatch.setattr(interrupt, "call_stoppable", lambda fn, args, info, long=True: fn(*args))
    plan = sim._plan(SC.robot, SC.controller, SC.reference, q0=SC.q0, actuator=SC.actuator,
                     **(LONG_RK4 | {"t_final": 40.0}))  # ~ 0.5 s of compute
    out = sim._outputs(plan)
    info = out[5]
    if way == "helper-thread":
        with another_wakeup_fd():
            interrupted_after(lambda: sim._run(plan, *out), 0.1)
    else:
        interrupted_after(lambda: sim._run(plan, *out), 0.1)
    if way.startswith("negative"):  # the old behaviour: the signal waited for the end of the run
        assert int(info[0]) == driver.ST_OK and info[1] == 40.0 and int(info[3]) == plan.options.n_records, info
    else:
        assert int(info[0]) == driver.ST_INTERRUPTED and 0.0 < info[1] < 20.0, info
    assert signal.set_wakeup_fd(-1) == -1  # the mechanism gave the wakeup fd back


def test_another_signal_handlers_exception_is_its_own_not_blamed_on_the_law():
    """A user's SIGALRM watchdog that raises TimeoutError during a compiled run was reported as "the controller's
    compiled law raised TimeoutError" (found by a review probe). Its exception now propagates as it is; a
    compiled law's own exception is still named as the law's (tests/test_user_law_runtime.py)."""
    def watchdog(signum, frame):
        raise TimeoutError("watchdog")

    previous = signal.signal(signal.SIGALRM, watchdog)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with pytest.raises(TimeoutError, match="watchdog"):
            SC.simulate(**(LONG_RK4 | {"t_final": 40.0}))
            time.sleep(5.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("stops", [True, False], ids=["stops", "negative-control-without-the-stop-request"])
def test_ctrl_c_stops_the_running_runs_of_simulate_batch_and_starts_no_further_one(stops, monkeypatch):
    solver = {**LONG_RK4, "t_final": 50.0}  # ~ 0.6 s of compute a run
    infos: list[np.ndarray] = []  # every run's info array, in the order the runs start
    real_run = sim._run
    signals: list[threading.Timer] = []

    def run(plan, *out):
        infos.append(out[5])
        if len(infos) == 3:  # the second run of the pool has started: SIGINT while both pool runs are under way
            signals.append(threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)))
            signals[0].start()
        real_run(plan, *out)

    monkeypatch.setattr(sim, "_run", run)
    if not stops:  # the running runs then go on to t_final (queued ones are still cancelled)
        monkeypatch.setattr(interrupt, "request_stop", lambda infos: None)
    variants = [{"q0": SC.q0 + 0.01 * k} for k in range(16)]
    common = {"robot": SC.robot, "controller": SC.controller, "reference": SC.reference, "actuator": SC.actuator}
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            sr.simulate_batch(variants, workers=2, **common, **solver)
            time.sleep(5.0)
    finally:
        for timer in signals:
            timer.join()
        signal.signal(signal.SIGINT, previous)
    status = [int(info[0]) for info in infos]
    assert 3 <= len(infos) <= 4, status  # the first (alone), the two running in the pool (one more by a race)
    assert status[0] == driver.ST_OK  # the first run, alone, had finished
    if stops:
        assert driver.ST_INTERRUPTED in status[1:3], status
    else:  # without the request the running runs went on to t_final
        assert status[1:3] == [driver.ST_OK, driver.ST_OK] and infos[1][1] == 50.0, status
