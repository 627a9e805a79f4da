"""The project's one way to compile a kernel: ``@kernel`` is Numba's ``njit`` with the house options.

* ``cache=True``: compiled code is written to disk, so a fresh process starts in well under a second
  (spacerobot/_jit_cache.py keeps that cache consistent with the sources);
* ``error_model="numpy"``: a division by zero gives inf/NaN, as in NumPy, instead of raising inside compiled
  code. Every kernel checks its results for finiteness and reports a status instead (the driver turns a
  non-finite command or state into "diverged" with its time and cause), so no compiled loop can end in a
  traceback; it also removes a zero test from every division (about 15 % of a PD step).

Use ``@kernel`` or ``@kernel(inline="always")`` / ``@kernel(parallel=True)``.
"""

from __future__ import annotations

import types
from functools import partial
from typing import Any

from numba import njit
from numba.core.dispatcher import Dispatcher

kernel = partial(njit, cache=True, error_model="numpy")


def python_twin(fn: Any) -> Any:
    """The interpreted twin of a compiled kernel: the same source run by Python, every compiled function it calls
    replaced by its own twin (recursively), so that it can call plain Python/NumPy functions (e.g. a prototype
    control law passed as an argument). Same arithmetic as the compiled code, up to rounding of libm; about
    10^3 times slower. Memoised."""
    if not isinstance(fn, Dispatcher):
        return fn
    if fn in _TWINS:
        return _TWINS[fn]
    py = fn.py_func
    glb: dict[str, Any] = {}
    twin = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
    _TWINS[fn] = twin
    for name, value in py.__globals__.items():
        glb[name] = python_twin(value) if isinstance(value, Dispatcher) else value
    return twin


_TWINS: dict[Any, Any] = {}
