"""Profile compiled code with Linux ``perf``: name Numba's JIT functions in the profile.

``perf`` shows JIT code as bare addresses unless the process writes ``/tmp/perf-<pid>.map`` (one line per function:
start address, size, name, hex). :func:`write_perf_map` writes it for every function compiled *in this process*
(code loaded from Numba's disk cache has no module to read addresses from, so profile with an empty
``NUMBA_CACHE_DIR``). This is how the driver's reference-counting cost was found (docs/derivation.md section 14).

Usage (a 30 s PD run, repeated; any script can call ``write_perf_map()`` after its first run)::

    NUMBA_CACHE_DIR=$(mktemp -d) perf record -F 2000 -o /tmp/perf.data python benchmarks/perf_map.py
    perf report -i /tmp/perf.data --sort sym --stdio | head -40
"""

from __future__ import annotations

import gc
import os
import re
import time

import numpy as np


def write_perf_map() -> int:
    """Write /tmp/perf-<pid>.map for every function compiled so far in this process; returns their count."""
    from numba.core import codegen

    symbols: dict[int, str] = {}
    for obj in gc.get_objects():
        if not isinstance(obj, codegen.CPUCodeLibrary):
            continue
        try:
            module = obj._final_module
        except Exception:  # not finalised, or loaded from the cache
            continue
        for fn in module.functions:
            if fn.is_declaration:
                continue
            try:
                address = obj.get_pointer_to_function(fn.name)
            except Exception:
                continue
            if address:
                symbols[address] = re.sub(r"_ZN\d+", "", fn.name)[:120]
    addresses = sorted(symbols)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for i, a in enumerate(addresses):
            size = min((addresses[i + 1] - a) if i + 1 < len(addresses) else 4096, 1 << 20)
            fh.write(f"{a:x} {size:x} {symbols[a]}\n")
    return len(addresses)


def main() -> None:
    import spacerobot as sr

    robot = sr.Robot.paper()
    args = (robot, sr.PD.from_inertia(robot), sr.SumOfSines.paper())
    kw = {"q0": np.array([1.5, 1.0, 1.0]), "t_final": 30.0, "dt": 1e-3, "actuator": sr.Actuator.paper(),
          "record_dt": 0.1}
    sr.simulate(*args, **kw)
    print(f"{write_perf_map()} compiled functions named in /tmp/perf-{os.getpid()}.map")
    t0 = time.perf_counter()
    for _ in range(40):
        sr.simulate(*args, **kw)
    print(f"30 s PD run: {(time.perf_counter() - t0) / 40 * 1e3:.1f} ms (mean of 40, under perf)")


if __name__ == "__main__":
    main()
