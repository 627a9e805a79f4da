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


def _address_lookups_during(monkeypatch, calls):
    """Run ``calls()`` and count the code-address lookups Numba asks LLVM for meanwhile."""
    from numba.core.codegen import JITCodeLibrary

    seen = []
    numba_lookup = JITCodeLibrary.get_pointer_to_function

    def counting(self, name):
        seen.append(name)
        return numba_lookup(self, name)

    monkeypatch.setattr(JITCodeLibrary, "get_pointer_to_function", counting)
    return calls(), seen


def test_the_code_addresses_of_a_fast_argument_are_memoised_and_equal_numbas(monkeypatch):
    """Numba's argument conversion asks for the wrapper's and the code's address at every call
    (numba.experimental.function_type._get_wrapper_address / _get_jit_address); for a fast argument they come from
    a memo after the first call, and they are the addresses Numba's own lookups give."""
    from numba.experimental import function_type as ft

    w = np.array([1.0, 2.0, 3.0])
    xs = (0.5, 2.0, -1.0, 3.0)
    weighted, caller = _make()  # negative control: a plain dispatcher is looked up at every call
    plain, seen = _address_lookups_during(monkeypatch, lambda: [caller(weighted, x, w) for x in xs])
    monkeypatch.undo()
    assert len(seen) >= 2 * len(xs)

    weighted, caller = _make()
    fast_function_argument(weighted)
    fast, seen = _address_lookups_during(monkeypatch, lambda: [caller(weighted, x, w) for x in xs])
    monkeypatch.undo()
    assert fast == plain == [4.0, 13.0, -5.0, 19.0]
    assert len(seen) <= 2 < 2 * len(xs)  # one per signature object, then the memo
    sig = types.FunctionType(_SIG).signature
    for name in ("_get_wrapper_address", "_get_jit_address"):
        memoised = getattr(ft, name)
        assert memoised.__wrapped__(weighted, sig) == memoised(weighted, sig) > 0  # Numba's own answer


def test_the_memo_is_only_for_fast_arguments_a_recompiled_plain_dispatcher_gets_its_new_code():
    """A fast argument is never recompiled (fast_function_argument's contract), so its address is memoised; any
    other dispatcher goes to Numba's own lookup every time, so after a recompile it is called at its new code.
    The old code is kept alive here, so that the new code cannot reuse its address."""
    from numba.experimental import function_type as ft

    sig = types.FunctionType(_SIG).signature
    w = np.array([1.0, 2.0, 3.0])
    for fast in (False, True):
        weighted, caller = _make()
        if fast:
            fast_function_argument(weighted)
        old = weighted.overloads[_SIG.args]  # keeps the old code (and its address) alive
        before = ft._get_jit_address(weighted, sig)
        assert caller(weighted, 1.0, w) == 7.0
        weighted.recompile()
        cres = Dispatcher.get_compile_result(weighted, sig)  # Numba's own, past any memo: the new code
        new = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
        assert new != before and old is not weighted.overloads[_SIG.args]
        # plain: the lookup follows the recompile; fast: the memo keeps the old address (the documented contract)
        assert ft._get_jit_address(weighted, sig) == (before if fast else new)
