"""The baseline presets' inertia scale, diag D(0), comes from the mass-matrix kernel's interpreted twin
(``Robot.mass_matrix(q, compiled=False)``, control/gains.py::inertia_diagonal), so that constructing
``PD.default`` / ``SMC.default`` / ``PNN.default`` compiles nothing on a cold cache.

Checked against the compiled kernel bit for bit at q = 0, and to 1e-15 at any q, on robots of 1 to 6 links and
random link parameters; negative controls show that the comparisons see a change of one ulp (or 1e-6 rad). A
fresh process shows that the presets leave the kernel uncompiled and unloaded, and that the same probe sees the
kernel once it is called (the negative control of that check).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import spacerobot as sr
from full_planar_model import random_robot_parameters
from spacerobot.control import gains


def _random_robot(rng: np.random.Generator, n_links: int) -> sr.Robot:
    return sr.Robot(**random_robot_parameters(rng, n_links))


@pytest.mark.parametrize("n_links", [1, 2, 3, 4, 6])
def test_the_twin_gives_the_compiled_mass_matrix_diagonal_bit_for_bit(n_links: int) -> None:
    rng = np.random.default_rng(100 + n_links)
    robots = [_random_robot(rng, n_links) for _ in range(5)]
    if n_links == 2:
        robots.append(sr.Robot.paper())
    for robot in robots:
        compiled = np.diag(robot.mass_matrix(np.zeros(robot.n_dof)))
        twin = gains.inertia_diagonal(robot)
        assert twin.dtype == np.float64 and twin.shape == (robot.n_dof,)
        assert np.array_equal(twin, compiled), (twin - compiled)
        # negative control: the comparison sees a one-ulp change
        assert not np.array_equal(np.nextafter(twin, np.inf), compiled)


@pytest.mark.parametrize("n_links", [1, 2, 4])
def test_the_interpreted_mass_matrix_agrees_with_the_compiled_one_at_any_configuration(n_links: int) -> None:
    rng = np.random.default_rng(7 + n_links)
    robot = _random_robot(rng, n_links)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, robot.n_dof)
        D = robot.mass_matrix(q, compiled=False)
        np.testing.assert_allclose(D, robot.mass_matrix(q), rtol=1e-15, atol=1e-15 * np.abs(D).max())
    # negative control: the same comparison rejects the matrix of a configuration 1e-6 rad away
    assert not np.allclose(robot.mass_matrix(q + 1e-6, compiled=False), robot.mass_matrix(q), rtol=1e-15,
                           atol=1e-15 * np.abs(D).max())


def test_the_paper_robot_keeps_its_documented_scale_and_the_presets_use_it() -> None:
    robot = sr.Robot.paper()
    d0 = gains.inertia_diagonal(robot)
    np.testing.assert_allclose(d0, [33.542, 9.851, 2.202], atol=1e-3)
    kp, kd = gains.pd_gains(robot)
    pd = sr.PD.default(robot)
    assert np.array_equal(pd.kp, kp) and np.array_equal(pd.kd, kd) and np.array_equal(kp, gains.PD_WN ** 2 * d0)


_PROBE = """
import json, sys
import numpy as np
import spacerobot as sr
from spacerobot.model import kernels
robot = sr.Robot.paper()
sr.PD.default(robot); sr.SMC.default(robot); sr.PNN.default(robot)
after_presets = len(kernels.mass_matrix_into.overloads)
robot.mass_matrix(np.zeros(3))
print(json.dumps([after_presets, len(kernels.mass_matrix_into.overloads)]))
"""


def test_constructing_the_baseline_presets_compiles_no_kernel() -> None:
    out = subprocess.run([sys.executable, "-c", _PROBE], check=True, capture_output=True, text=True)
    after_presets, after_call = json.loads(out.stdout.strip().splitlines()[-1])
    assert after_presets == 0
    assert after_call == 1  # negative control: the probe sees a compiled (or cache-loaded) kernel
