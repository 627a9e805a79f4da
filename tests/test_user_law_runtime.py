"""A user's law that misbehaves only after t = 0 (where the contract's dry run cannot see it): a plain Python law
that writes into an input, or any law that raises, is a one-line ConfigError naming the law and the time, not a
run that goes on "ok" with a changed state, nor an "internal error" (found by a user probe).

Negative control: the same laws, well-behaved before t = 0.1 s, run "ok" over [0, 0.1] and agree with the clean
law there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

import spacerobot as sr

LAYOUT = sr.Layout("kp", "kd")
ROBOT = sr.Robot.paper()
RUN = {"q0": [0.3, 0.2, 0.1], "dt": 1e-3}


def _pd(q, dq, qd, dqd, v):
    v[:] = -25.0 * (q - qd) - 10.0 * (dq - dqd)


def clean_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):  # written out: njit(clean_law) is its compiled twin
        v[i] = -25.0 * (q[i] - qd[i]) - 10.0 * (dq[i] - dqd[i])
    return 0


def writes_q_later(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    _pd(q, dq, qd, dqd, v)
    if t > 0.1:
        q[0] = 0.0  # changed the plant's state: the run went on "ok", 0.36 rad off
    return 0


def writes_reference_later(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    _pd(q, dq, qd, dqd, v)
    if t > 0.1:
        qd[:] = 0.0  # changed the recorded reference
    return 0


def raises_later(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    _pd(q, dq, qd, dqd, v)
    if t > 0.1:
        raise RuntimeError("user bug after 0.1 s")
    return 0


@njit
def compiled_raises_later(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):
        v[i] = -25.0 * (q[i] - qd[i]) - 10.0 * (dq[i] - dqd[i])
    if t > 0.1:
        raise ValueError("compiled user bug after 0.1 s")
    return 0


def _controller(fn):
    @dataclass(frozen=True, eq=False)
    class Law(sr.Controller):
        law = staticmethod(fn)

        def pack(self, m: int) -> np.ndarray:
            return LAYOUT.pack(kp=np.full(m, 25.0), kd=np.full(m, 10.0))

    Law.__name__ = Law.__qualname__ = fn.__name__
    return Law()


@pytest.mark.parametrize(("fn", "said"), [
    (writes_q_later, r"writes_q_later's law writes into one of its inputs \(q, dq, z, qd, dqd, ddqd, cp\) at "
                     r"t = 0\.10\d* s"),
    (writes_reference_later, r"writes_reference_later's law writes into one of its inputs .* at t = 0\.10\d* s"),
    (raises_later, r"raises_later's law raised RuntimeError at t = 0\.10\d* s: user bug after 0\.1 s"),
    (compiled_raises_later, r"the controller's compiled law raised ValueError during the run: compiled user bug "
                            r"after 0\.1 s"),
], ids=["writes-q", "writes-qd", "raises", "compiled-raises"])
def test_a_law_that_misbehaves_after_t_0_stops_the_run_with_one_line_naming_it(fn, said):
    ctl = _controller(fn)
    with pytest.raises(sr.ConfigError, match=said) as info:
        sr.simulate(ROBOT, ctl, t_final=0.5, **RUN)
    assert "\n" not in str(info.value)
    # negative control: before the misbehaviour the same law runs ok, as the clean one does
    early = sr.simulate(ROBOT, ctl, t_final=0.1, **RUN)
    clean = sr.simulate(ROBOT, _controller(clean_law), t_final=0.1, **RUN)
    assert early.status == "ok"
    np.testing.assert_allclose(early.q, clean.q, rtol=0, atol=1e-12)


def test_the_guard_leaves_the_simulators_arrays_writable_and_a_clean_law_unchanged():
    """The inputs are read-only only while the law runs: the interpreted driver still writes them between calls,
    and the clean Python law gives its compiled twin's trajectory (the guard changes nothing else)."""
    py = sr.simulate(ROBOT, _controller(clean_law), t_final=0.3, **RUN)
    compiled = sr.simulate(ROBOT, _controller(njit(clean_law)), t_final=0.3, **RUN)
    assert py.status == compiled.status == "ok"
    np.testing.assert_allclose(py.q, compiled.q, rtol=0, atol=1e-12)


def test_a_read_only_array_of_the_users_own_is_not_called_a_write_into_an_input():
    """The law that writes into a read-only array of its own was told it "writes into one of its inputs" (the
    check matched the text "read-only"; found by a review probe). Negative control: a write into q still is."""
    table = np.zeros(3)
    table.setflags(write=False)

    def writes_own_table(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
        _pd(q, dq, qd, dqd, v)
        if t > 0.1:
            table[0] = 1.0
        return 0

    with pytest.raises(sr.ConfigError, match=r"writes_own_table's law raised ValueError at t = 0\.10\d* s: "
                                             r"assignment destination is read-only"):
        sr.simulate(ROBOT, _controller(writes_own_table), t_final=0.5, **RUN)
    with pytest.raises(sr.ConfigError, match=r"writes into one of its inputs"):
        sr.simulate(ROBOT, _controller(writes_q_later), t_final=0.5, **RUN)

