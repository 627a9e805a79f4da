"""_jit.kernel(refcounts=False): the closed loop's hot path is compiled without Numba's reference counting.

Two checks: (1) on kernels compiled here, the option removes every ``NRT_incref`` / ``NRT_decref`` call from the
compiled code (LLVM IR), and a kernel compiled the default way keeps them (the negative control); (2) every function
the driver calls at a stage or a record carries the option: the stage evaluator and the record, the kernels linked
into them (model, actuator, disturbance), both record stores, the sampler, every built-in law and every reference
kernel. (Numba returns no real IR for code loaded from its cache, so (2) reads the compile options, which (1)
shows to be what removes the calls.) That the results do not change is what the reproduction's byte-identical
metrics and the rest of the suite show.
"""

import numpy as np
import pytest

import spacerobot.reference as ref
from spacerobot._jit import REFCOUNT_FREE, kernel
from spacerobot.actuators import actuate_into, dead_zone_inverse_into
from spacerobot.control import builtin_names, controller_class
from spacerobot.environment import add_disturbance
from spacerobot.model.kernels import forward_dynamics_into
from spacerobot.sim import driver

pytestmark = pytest.mark.skipif(not REFCOUNT_FREE, reason="this Numba has no _nrt option: kernels keep their counts")


def refcount_calls(dispatcher, sig) -> int:
    """Calls of Numba's reference-counting functions in the code of ``dispatcher`` for ``sig``, compiled here."""
    ir = dispatcher.inspect_llvm(sig.args)
    return ir.count("call void @NRT_incref") + ir.count("call void @NRT_decref")


def counts_references(dispatcher) -> bool:
    """False if ``dispatcher`` is compiled without reference counting (``kernel(refcounts=False)``)."""
    return dispatcher.targetoptions.get("_nrt", True) is not False


def _pair():
    """The same small kernel (it binds arrays through an inlined helper, as the driver's ``_command`` does),
    compiled with and without reference counting."""

    @kernel(inline="always", cache=False)
    def add_into(a, b, out):
        for i in range(a.shape[0]):
            out[i] = a[i] + b[i]

    def body(a, b, out):
        add_into(a, b, out)
        add_into(out, b, out)
        return out[0]

    return kernel(body, cache=False), kernel(body, refcounts=False, cache=False)


def test_the_check_finds_reference_counting_in_a_default_kernel_and_none_without():
    counted, free = _pair()
    a, b = np.arange(3.0), np.ones(3)
    assert counted(a, b, np.zeros(3)) == free(a, b, np.zeros(3)) == 2.0  # the same code, the same result
    assert refcount_calls(counted, counted.nopython_signatures[0]) > 0  # negative control: the check can fail
    assert refcount_calls(free, free.nopython_signatures[0]) == 0
    assert counts_references(counted) and not counts_references(free)


def test_refcount_free_kernel_refuses_to_allocate():
    from numba.core.errors import TypingError

    @kernel(refcounts=False, cache=False)
    def allocates(n):
        return np.zeros(n).sum()

    with pytest.raises(TypingError):
        allocates(3)


#: what the stage evaluator and the record call directly (linked into them), besides the law and the reference
LINKED = [driver._split_state, driver._state_check, driver._accumulate, driver._dopri_dense, forward_dynamics_into,
          actuate_into, dead_zone_inverse_into, add_disturbance, driver._rk_stages_inlined, driver._record_inlined]


@pytest.mark.parametrize("name", sorted(driver._HELPERS))
def test_driver_helpers_count_no_references(name):
    assert not counts_references(driver._HELPERS[name][0])


@pytest.mark.parametrize("fn", LINKED, ids=lambda f: f.__name__)
def test_kernels_linked_into_the_stages_and_the_record_count_no_references(fn):
    assert not counts_references(fn)


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_law_counts_no_references(name):
    assert not counts_references(controller_class(name).law)


def _references():
    seen, todo = [], [ref.Reference]
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if "kernel" in vars(cls):
            seen.append(cls)
    return sorted(seen, key=lambda c: c.__name__)


@pytest.mark.parametrize("cls", _references(), ids=lambda c: c.__name__)
def test_every_reference_kernel_counts_no_references(cls):
    assert not counts_references(cls.kernel)


def test_every_reference_class_was_found():
    assert {c.__name__ for c in _references()} >= {"SumOfSines", "Quintic", "Sampled", "QuinticHermite"}


def test_a_numba_without_the_option_compiles_the_kernel_with_its_counts(monkeypatch):
    import spacerobot._jit as jit

    monkeypatch.setattr(jit, "REFCOUNT_FREE", False)
    first = kernel(lambda a: a[0], refcounts=False, cache=False)
    assert counts_references(first) and first(np.ones(2)) == 1.0


@pytest.mark.parametrize("twin, fn", [(driver._rk_stages_inlined, driver._rk_stages),
                                      (driver._record_inlined, driver._record)], ids=["stages", "record"])
def test_the_dopri5_entrys_inlined_twins_are_the_same_code_under_their_own_cache_name(twin, fn):
    assert twin.py_func.__code__ is fn.py_func.__code__  # one source: the twin cannot drift from the helper
    assert twin.py_func.__qualname__ != fn.py_func.__qualname__  # its own entry in Numba's cache
    assert twin.targetoptions["forceinline"] and twin.targetoptions["no_cpython_wrapper"]
    assert not fn.targetoptions.get("forceinline", False)  # the rk4 helpers keep their own compile (cold start)
