"""Every controller drives a chain with more links than the paper's (n = 3, four coordinates).

The paper's presets carry three-entry gains and are refused for four coordinates with a ConfigError naming the
gain (checked below); with scalar gains, which broadcast, every law runs on the general-n kernels.
"""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr

ROBOT = sr.Robot(masses=[40.0, 4.0, 3.0, 2.0], inertias=[16.67, 1.5, 1.5, 1.0], lengths=[1.0, 1.0, 1.0, 1.0],
                 com_offsets=[0.5, 0.5, 0.5, 0.5])
PLANT = ROBOT.replace(masses=[44.0, 4.8, 3.6, 2.4])  # +10/+20/+20/+20 %: the controllers' model is off
FUNNEL = sr.Funnel(Ts=3.0)
Q0 = [0.5, 0.3, 0.3, 0.2]
T_FINAL = 6.0


def _run(controller):
    return sr.simulate(PLANT, controller, q0=Q0, t_final=T_FINAL, dt=1e-3, actuator=sr.Actuator.paper())


def test_funnel_controllers_keep_four_errors_inside_the_funnel_after_Ts() -> None:
    # measured max |e| after Ts: MBFT 2.4e-3 rad, NNFT (K3 = 10, K4 = 60) 5.3e-3 rad, against bounds >= 0.075
    for ctl in (sr.MBFT.paper(nominal=ROBOT, funnel=FUNNEL, K3=0.5, K4=6.0),
                sr.NNFT.paper(funnel=FUNNEL, K3=10.0, K4=60.0)):
        res = _run(ctl)
        assert res.ok, res.message
        after = res.t >= FUNNEL.Ts
        assert np.all(FUNNEL.contains(res.t[after], res.e[after])), type(ctl).__name__
        assert res.z.shape[1] == ctl.state_size(4)


def test_baselines_run_on_four_coordinates_and_pd_is_the_worst() -> None:
    # measured max |e| over the last second: SMC 3.7e-3, PNN 0.11, PD 0.27 rad
    worst = {}
    for ctl in (sr.PD.from_inertia(ROBOT), sr.SMC.default(ROBOT), sr.PNN.default(ROBOT)):
        res = _run(ctl)
        assert res.ok, res.message
        worst[type(ctl).__name__] = float(np.abs(res.e[res.t >= T_FINAL - 1.0]).max())
    assert worst["SMC"] < worst["PNN"] and worst["SMC"] < worst["PD"]


def test_the_papers_three_coordinate_presets_are_refused_for_four_coordinates() -> None:
    with pytest.raises(sr.ConfigError, match="K3 has 3 entries, the robot has 4 coordinates"):
        sr.MBFT.paper(nominal=ROBOT)
    with pytest.raises(sr.ConfigError, match="has 3 entries, the robot has 4 coordinates"):
        _run(sr.NNFT.paper())
