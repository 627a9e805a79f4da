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

from functools import partial

from numba import njit

kernel = partial(njit, cache=True, error_model="numpy")
