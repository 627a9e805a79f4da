"""_jit.fast_function_argument: a dispatcher passed as a first-class function argument is converted to its code's
address from a memo (one Numba lookup per signature object, instead of two at every call), with the same results."""

import numpy as np
from numba import njit, types
from numba.core.dispatcher import Dispatcher

from spacerobot._jit import fast_function_argument

_SIG = types.float64(types.float64, types.float64[::1])
_CALLER_SIG = types.float64(types.FunctionType(_SIG), types.float64, types.float64[::1])


def _make():
    """A fresh (law-like) function and a locked caller that takes it as a first-class function argument."""

    @njit(cache=False)
    def weighted(x, w):
        return x * w.sum()

    @njit(cache=False)
    def caller(f, x, w):
        return f(x, w) + 1.0

    weighted.compile(_SIG)
    caller.compile(_CALLER_SIG)
    caller.disable_compile()
    return weighted, caller


def _lookups_during(monkeypatch, fn, calls):
    """Run ``calls()`` and count Numba's own compile-result lookups of ``fn`` meanwhile."""
    seen = []
    numba_lookup = Dispatcher.get_compile_result

    def counting(self, sig):
        if self is fn:
            seen.append(sig)
        return numba_lookup(self, sig)

    monkeypatch.setattr(Dispatcher, "get_compile_result", counting)
    return calls(), seen


def test_the_memo_gives_the_same_results_with_one_lookup_per_signature(monkeypatch):
    w = np.array([1.0, 2.0, 3.0])
    xs = (0.5, 2.0, -1.0)

    weighted, caller = _make()  # negative control: without the memo, Numba looks up at every call (twice)
    plain, seen = _lookups_during(monkeypatch, weighted, lambda: [caller(weighted, x, w) for x in xs])
    monkeypatch.undo()
    assert plain == [4.0, 13.0, -5.0]
    assert len(seen) >= 2 * len(xs)

    weighted, caller = _make()

    def memoised_calls():
        assert fast_function_argument(weighted) is weighted  # in place
        assert fast_function_argument(weighted) is weighted  # idempotent
        return [caller(weighted, x, w) for x in xs]

    memoised, seen = _lookups_during(monkeypatch, weighted, memoised_calls)
    assert memoised == plain
    # one miss per signature object (Numba's conversion uses one for the wrapper's address, one for the code's),
    # then the memo: the count does not grow with the calls
    assert len(seen) == len({id(s) for s in seen}) <= 2 < 2 * len(xs)
    assert all(s.args == _SIG.args for s in seen)


def test_anything_but_a_dispatcher_is_returned_unchanged():
    def f(x):
        return x

    assert fast_function_argument(f) is f
    assert fast_function_argument(None) is None
