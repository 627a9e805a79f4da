"""``NUMBA_DISABLE_JIT=1`` (Numba's debugging switch: every ``@njit`` function stays plain Python, so a debugger
can step into a kernel or a law) runs the package interpreted, with the compiled run's trajectory to rounding.

It used to break ``import spacerobot``: the driver's inlined twins needed a dispatcher, and the ``borrow``
intrinsic cannot run in Python. Checked in a subprocess against the same runs compiled, for a model-free and a
model-based law on both integrators; the negative control is a run from another initial state, which the same
comparison rejects.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import spacerobot as sr

_RUN = """
import json, sys
import numpy as np
import spacerobot as sr
from numba import config
r = sr.Robot.paper()
out = {"jit_disabled": bool(config.DISABLE_JIT)}
for name, ctl in (("pd", sr.PD.default(r)), ("mbft", sr.MBFT.paper())):
    for method in ("rk4", "dopri5"):
        res = sr.simulate(r, ctl, q0=[1.5, 1.0, 1.0], t_final=0.1, dt=1e-3, actuator=sr.Actuator.paper(),
                          method=method)
        out[f"{name}_{method}"] = [res.status.value, np.column_stack([res.q, res.dq, res.tau]).tolist()]
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def interpreted() -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", _RUN], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", ["pd", "mbft"])
@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_an_interpreted_run_gives_the_compiled_trajectory(interpreted: dict, name: str, method: str) -> None:
    assert interpreted["jit_disabled"] is True
    status, rows = interpreted[f"{name}_{method}"]
    assert status == "ok"
    r = sr.Robot.paper()
    ctl = sr.PD.default(r) if name == "pd" else sr.MBFT.paper()

    def compiled(q0: list[float]) -> np.ndarray:
        res = sr.simulate(r, ctl, q0=q0, t_final=0.1, dt=1e-3, actuator=sr.Actuator.paper(), method=method)
        return np.column_stack([res.q, res.dq, res.tau])

    got = np.array(rows)
    np.testing.assert_allclose(got, compiled([1.5, 1.0, 1.0]), rtol=1e-11, atol=1e-11)
    # negative control: the same comparison rejects a run from a state 1e-6 rad away
    other = compiled([1.5 + 1e-6, 1.0, 1.0])
    assert not np.allclose(got, other, rtol=1e-11, atol=1e-11)
