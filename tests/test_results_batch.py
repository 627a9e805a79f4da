"""BatchResult is read-only like SimulationResult (without copying its arrays), and simulate_batch refuses a bad
``workers`` and a variant that is not a dict in one line."""

from __future__ import annotations

import numpy as np
import pytest

from spacerobot import PD, Robot, simulate_batch
from spacerobot.errors import ConfigError
from spacerobot.sim.simulate import BatchResult

ROBOT = Robot.paper()
COMMON = {"robot": ROBOT, "controller": PD.from_inertia(ROBOT), "t_final": 0.2, "dt": 1e-3, "record_dt": 1e-2}
Q0S = [[1.5, 1.0, 1.0], [0.2, -0.3, 0.1]]
ARRAYS = ("t", "q", "dq", "z", "qd", "v", "tau", "status_time", "n_recorded", "e")


@pytest.fixture(scope="module")
def batch() -> BatchResult:
    return simulate_batch([{"q0": q} for q in Q0S], **COMMON)


@pytest.mark.parametrize("name", ARRAYS)
def test_batch_arrays_are_read_only_like_a_simulation_result(batch, name):
    a = getattr(batch, name)
    assert not a.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        a[(0,) * a.ndim] = 1.0
    assert not batch[0].q.flags.writeable  # the per-run results already were


def test_batch_arrays_are_views_not_copies_and_the_callers_arrays_keep_their_flags():
    R, N, m = 2, 5, 3
    y = np.zeros((R, N, 3 * m))
    t = np.arange(N, dtype=float)
    b = BatchResult(t=t, q=y[:, :, :m], dq=y[:, :, m:2 * m], z=y[:, :, 2 * m:], qd=np.zeros((R, N, m)),
                    v=np.zeros((R, N, m)), tau=np.zeros((R, N, m)), status=["ok", "ok"],
                    status_time=np.ones(R), n_recorded=np.full(R, N), results=[])
    assert np.shares_memory(b.q, y) and np.shares_memory(b.z, y) and np.shares_memory(b.t, t)  # no copy
    assert t.flags.writeable and y.flags.writeable  # the caller's arrays are left as they were
    assert not b.q.flags.writeable and not b.t.flags.writeable
    assert b.status == ("ok", "ok") and b.results == ()


@pytest.mark.parametrize("workers", [-3, 0, "2", 2.0, True, [2]])
def test_bad_workers_is_refused_in_one_line(workers):
    with pytest.raises(ConfigError, match=r"^workers must be a positive integer or None") as info:
        simulate_batch([{"q0": Q0S[0]}], workers=workers, **COMMON)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("workers", [None, 1, 2, np.int64(2)])
def test_good_workers_are_accepted(workers):  # negative control
    b = simulate_batch([{"q0": q} for q in Q0S], workers=workers, **COMMON)
    assert b.status == ("ok", "ok")


@pytest.mark.parametrize("variant", [[1.0, 1.5], (1.0, 1.5, 0.5), 1.5, "q0"])
def test_a_variant_that_is_not_a_dict_is_reported_as_such(variant):
    with pytest.raises(ConfigError, match=r"^variant 1 must be a dict of simulate\(\) arguments") as info:
        simulate_batch([{"q0": Q0S[0]}, variant], **COMMON)
    assert "unknown argument" not in str(info.value) and "\n" not in str(info.value)


def test_a_variant_with_a_typo_is_still_an_unknown_argument():  # negative control: dicts reach the keyword check
    with pytest.raises(ConfigError, match=r"variant 0: unknown argument\(s\) \['q00'\]"):
        simulate_batch([{"q00": Q0S[0]}], **COMMON)


def test_indexing_past_the_runs_says_which_runs_there_are_and_iteration_still_ends() -> None:
    """batch[5] of a 2-run batch was a bare "tuple index out of range" (found by a user probe). Still an
    IndexError, which iteration relies on (the negative control: list(batch) ends at the last run)."""
    batch = simulate_batch([{"q0": q} for q in Q0S[:2]], **COMMON)
    with pytest.raises(IndexError, match=r"^run 5 of a batch of 2 runs \(0 to 1, or negative from the end\)$"):
        batch[5]
    with pytest.raises(TypeError, match="indexed by a run number"):
        batch["q"]  # type: ignore[index]
    assert len(list(batch)) == 2 and batch[-1] is batch.results[1]
