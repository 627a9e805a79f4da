"""The project's one way to compile a kernel: ``@kernel`` is Numba's ``njit`` with the house options.

* ``cache=True``: compiled code is written to disk, so a fresh process starts in well under a second
  (spacerobot/_jit_cache.py keeps that cache consistent with the sources);
* ``error_model="numpy"``: a division by zero gives inf/NaN, as in NumPy, instead of raising inside compiled
  code. Every kernel checks its results for finiteness and reports a status instead (the driver turns a
  non-finite command or state into "diverged" with its time and cause), so no compiled loop can end in a
  traceback; it also removes a zero test from every division (about 15 % of a PD step).

Use ``@kernel`` or ``@kernel(inline="always")`` / ``@kernel(parallel=True)``; ``@kernel(refcounts=False)`` for a hot
kernel that allocates no array (:func:`kernel`).

:func:`borrow` gives a compiled caller views of its arrays that carry no reference count, for hot loops;
:func:`fast_function_argument` makes a dispatcher cheap to pass as a first-class function argument (its
compile-result lookup, and Numba's two code-address lookups at every call, memoised).
"""

from __future__ import annotations

import functools
import types
from functools import partial
from typing import Any

from numba import config as numba_config
from numba import njit
from numba import types as nbtypes
from numba.core import cgutils
from numba.core.dispatcher import Dispatcher
from numba.extending import intrinsic


def _numba_has_nrt_option() -> bool:
    try:
        from numba.core.cpu import CPUTargetOptions
    except ImportError:  # pragma: no cover - a Numba that moved it
        return False
    return hasattr(CPUTargetOptions, "_nrt")


#: whether this Numba can compile a kernel without reference counting (its ``_nrt`` option)
REFCOUNT_FREE = _numba_has_nrt_option()


def kernel(fn: Any = None, *, refcounts: bool = True, **options: Any) -> Any:
    """``numba.njit(fn, cache=True, error_model="numpy", **options)``: ``@kernel``, ``@kernel(inline="always")``,
    ``@kernel(refcounts=False)``.

    ``refcounts=False`` compiles the kernel without Numba's reference counting (its NRT, ``_nrt=False``): only
    for hot kernels that neither allocate nor return an array (Numba refuses to compile an allocation there; an
    array returned would miss the count its compiled caller later releases). Numba increments and decrements the
    count of an array each time compiled code binds it to a name, a call's argument or an inlined helper's
    parameter included, and its pruning pass leaves most of those calls in a function that calls a first-class
    function. On the driver's borrowed arrays (:func:`borrow`) each is a call that tests NULL; the inlined
    ``_command`` alone made 15 increments and 9 decrements per stage. Compiled without them, the driver, the model,
    actuator and reference kernels and the built-in laws cut the CPU of a 30 s PD campaign run by about 16 % and
    of an MBFT run by 14-30 % (docs/derivation.md section 14), with the same results bit for bit: nothing else in
    the code changes. ``options`` may override ``cache`` (tests). With a Numba that no longer has the option
    (:data:`REFCOUNT_FREE` false), ``refcounts=False`` is ignored: the same code, counted.
    """
    if fn is None:
        return partial(kernel, refcounts=refcounts, **options)
    if not refcounts and REFCOUNT_FREE:
        options["_nrt"] = False
    return njit(fn, **{"cache": True, "error_model": "numpy", **options})


@intrinsic
def borrow(typingctx: Any, arr: Any) -> Any:
    """``borrow(a)`` in compiled code: a view of array ``a`` (same data, shape and strides) without a reference
    count (its NRT meminfo and parent are NULL).

    Why: Numba increments and decrements the reference count of every array argument of a compiled function at
    each call (atomic operations, about 5-15 ns each), and its reference-count pruning pass cannot remove them in
    a function that calls a first-class function (a control law, a reference). The driver's stage function takes
    25 arrays, so those calls were about a quarter of a PD step. On a borrowed view they reduce to a NULL test.

    Only for views that live no longer than the array they borrow from: the entry point borrows its own
    arguments and passes the views down; a view is never returned, stored or boxed to Python. In plain Python
    (the interpreted twin) it is the identity.
    """
    if not isinstance(arr, nbtypes.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ary = context.make_array(arr)(context, builder, value=args[0])
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()

    return arr(arr), codegen


def fast_function_argument(fn: Any) -> Any:
    """``fn`` (a Numba dispatcher; anything else is returned as it is), made cheap to pass as a first-class
    function argument: its compile-result lookup is memoised per signature object. Idempotent; returns ``fn``.

    Why: at every call of a compiled function, Numba converts each dispatcher argument to the addresses of its
    compiled code with two ``get_compile_result(sig)`` lookups, and each one hashes the whole signature (Numba's
    types do not cache their hashes; the driver's stage and record helpers have 33 arguments, some of them
    function types with signatures of their own). That was ~1 ms of a 1.9 ms simulate() of one step
    (benchmarks/bench_simulator.py prints this "per-call overhead"). The signature Numba passes is the same object
    at every call (a constant of the caller's compiled argument conversion; one for the wrapper's address, one for
    the code's), so a lookup by its identity is exact; a miss (any other signature object) goes to Numba's own
    lookup. The code addresses Numba then asks for at every call come from a memo too (:func:`_memoised_address`).
    Numba's ``recompile()`` of ``fn`` after this would leave both memos on the old code: spacerobot never
    recompiles a dispatcher it runs.
    """
    if not isinstance(fn, Dispatcher) or "get_compile_result" in vars(fn):
        return fn
    lookup = fn.get_compile_result  # Numba's own (a bound method)
    memo: dict[int, tuple[Any, Any]] = {}

    def get_compile_result(sig: Any) -> Any:
        hit = memo.get(id(sig))
        if hit is None or hit[0] is not sig:
            hit = memo[id(sig)] = (sig, lookup(sig))
        return hit[1]

    fn.get_compile_result = get_compile_result
    _FAST[id(fn)] = fn  # holding fn keeps its id meaning this dispatcher
    return fn


_FAST: dict[int, Any] = {}  #: the dispatchers made fast by fast_function_argument, by id


def _memoised_address(original: Any) -> Any:
    """Numba's ``_get_wrapper_address`` / ``_get_jit_address`` (numba/experimental/function_type.py), memoised
    per (dispatcher, signature object) for the dispatchers of :func:`fast_function_argument`.

    Why: a compiled function's argument conversion calls these by name at every call, twice per first-class
    function argument, and each call checks that the whole signature is precise (recursively, over its 33
    argument types for the driver's helpers), then asks LLVM for the code's address through ctypes, inside a
    Numba event. For the driver's six function arguments that was about a third of a short simulate()'s Python
    cost (benchmarks/bench_simulator.py, "per-call overhead"). The answer only changes if the dispatcher is
    recompiled, which fast_function_argument already rules out; any other function goes to Numba's own code.
    """
    memo: dict[tuple[int, int], tuple[Any, Any]] = {}  # (id(func), id(sig)) -> (sig, address); func is in _FAST

    @functools.wraps(original)  # __wrapped__ = Numba's own: _install_address_memo's idempotence, and the tests
    def address(func: Any, sig: Any) -> Any:
        if id(func) not in _FAST:
            return original(func, sig)
        key = (id(func), id(sig))
        hit = memo.get(key)
        if hit is None or hit[0] is not sig:
            hit = memo[key] = (sig, original(func, sig))
        return hit[1]

    return address


def _install_address_memo() -> None:
    """Replace Numba's two address lookups by their memoised versions (idempotent; a Numba without them, or with
    another layout, is left alone)."""
    try:
        from numba.experimental import function_type as ft
    except ImportError:  # pragma: no cover - a Numba that moved the module: its own lookups, unmemoised
        return
    for name in ("_get_wrapper_address", "_get_jit_address"):
        original = getattr(ft, name, None)
        if callable(original) and not hasattr(original, "__wrapped__"):
            setattr(ft, name, _memoised_address(original))


_install_address_memo()


def python_twin(fn: Any) -> Any:
    """The interpreted twin of a compiled kernel: the same source run by Python, every compiled function it calls
    replaced by its own twin (recursively), so that it can call plain Python/NumPy functions (e.g. a prototype
    control law passed as an argument). Same arithmetic as the compiled code, up to rounding of libm; about
    10^2 times slower. Memoised."""
    if not isinstance(fn, Dispatcher):
        return fn
    if fn in _TWINS:
        return _TWINS[fn]
    py = fn.py_func
    glb: dict[str, Any] = {}
    twin = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
    _TWINS[fn] = twin
    for name, value in py.__globals__.items():
        glb[name] = python_twin(value) if isinstance(value, Dispatcher) else _PY_INTRINSICS.get(id(value), value)
    return twin


def _identity(a: Any) -> Any:
    return a


_PY_INTRINSICS: dict[int, Any] = {id(borrow): _identity}  # intrinsics -> what they are in interpreted code

if numba_config.DISABLE_JIT:  # pragma: no cover - tested in a subprocess (tests/test_disable_jit.py)
    # NUMBA_DISABLE_JIT=1 (Numba's debugging switch): every kernel is its plain Python function, and an
    # intrinsic cannot run in Python, so borrow is what it is in the interpreted twin
    borrow = _PY_INTRINSICS[id(borrow)]


_TWINS: dict[Any, Any] = {}
