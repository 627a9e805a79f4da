"""The controller contract (sim/contract.py): a user's mistake is a one-line ConfigError before anything runs.

Each mistake of tests/user_controllers/mistakes.py is refused with a message that says what is wrong, and the
correct controller next to it (the negative control) is accepted, so every check can fail both ways. The worst
of them, a compiled law that reads past its declared arrays, ran "ok" with a trajectory that changed from run to
run before the dry run existed: the test shows the compiled run itself cannot tell.
"""

from __future__ import annotations

import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from numba import njit

import spacerobot as sr
from spacerobot.control.base import controller_label
from spacerobot.scenarios import from_dict, shipped_text
from spacerobot.sim import contract

sys.path.insert(0, str(Path(__file__).parent / "user_controllers"))
import mistakes as M  # noqa: N812

ROBOT = sr.Robot.paper()
RUN = {"q0": [0.1, 0.2, -0.1], "t_final": 0.2}


def _refused(ctl: sr.Controller, *words: str, **kw) -> str:
    with pytest.raises(sr.ConfigError) as info:
        sr.simulate(ROBOT, ctl, **{**RUN, **kw})
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


def test_the_correct_pd_runs_compiled_and_interpreted_alike():
    a = sr.simulate(ROBOT, M.RightPD(), **RUN)
    b = sr.simulate(ROBOT, M.RightNumPyPD(), **RUN)
    assert a.status == b.status == "ok"
    assert np.max(np.abs(a.q - b.q)) < 1e-12


def test_a_law_reading_past_its_packed_parameters_is_refused_before_it_runs():
    _refused(M.ShortPack(), "ShortPack's law indexes past the end", "cp has 4 entries (pack(3))")


def test_the_compiled_run_alone_cannot_see_that_mistake(monkeypatch):
    """Why the dry run exists: bypass it and the compiled law reads whatever lies past cp, with status ok."""
    monkeypatch.setattr(contract, "dry_run", lambda *a, **k: None)
    res = sr.simulate(ROBOT, M.ShortPack(), **RUN)
    assert res.status != "internal error"  # no check inside the compiled run says anything about it


@pytest.mark.parametrize(("wrong", "right", "words"), [
    (M.UndeclaredState, M.DeclaredState, ("z and dz 0 (state_size(3))",)),
    (M.UndeclaredScratch, M.DeclaredScratch, ("ws 0 (workspace_size(3))",)),
])
def test_state_and_scratch_used_but_not_declared_are_refused_and_declared_run(wrong, right, words):
    _refused(wrong(), "indexes past the end", *words)
    assert sr.simulate(ROBOT, right(), **RUN).status == "ok"


def test_every_method_of_the_interface_is_checked_with_the_class_and_method_named():
    _refused(M.LongInitialState(), "LongInitialState.initial_state(3) must return 3 numbers", "(5,)")
    _refused(M.PackRaises(), "PackRaises.pack(3) failed: ValueError")
    _refused(M.NoPack(), "NoPack.pack(3) failed: NotImplementedError")
    _refused(M.DeclaredState(), "z0 must have 3 entries", z0=[0.0, 0.0])


def test_state_labels_that_would_overwrite_table_columns_are_refused():
    """They were accepted, and to_dataframe() then put a state in the t column and another in e_base."""
    _refused(M.RepeatedLabels(), "RepeatedLabels.state_labels(3) repeat ['x_int']")
    _refused(M.LabelsClash(), "LabelsClash.state_labels(3) include ['e_base', 't'], which the result table")
    res = sr.simulate(ROBOT, M.DeclaredState(), **RUN)  # the negative control: its own labels tabulate
    df = res.to_dataframe()
    assert np.array_equal(df["t"], res.t) and np.array_equal(df["e_base"], res.e[:, 0])
    assert list(df.columns[-3:]) == list(res.state_labels)


def test_a_state_whose_derivative_is_never_written_is_refused():
    """A declared state entry whose dz the law never writes used to be accepted silently (v is checked): the entry
    kept whatever was left in the buffer, so z drifted on a stale derivative. Negative control: DeclaredState,
    which writes every dz[i], runs."""
    _refused(M.ForgottenState(), "never writes dz[2]", "state_size(3) = 3")
    assert sr.simulate(ROBOT, M.DeclaredState(), **RUN).ok


def test_an_allocation_without_nrt_says_why_it_does_not_compile():
    """Numba 0.60's words for it ("Only accept returning of array passed into the function as argument") were
    not recognised: the message ended at the pass name ("Failed in nopython mode pipeline ... line 15")."""
    from spacerobot._jit import REFCOUNT_FREE

    if not REFCOUNT_FREE:
        pytest.skip("this Numba has no _nrt option")
    _refused(M.AllocatesWithoutNRT.make(), "does not compile", "it allocates an array", "_nrt=False cannot")


def test_plain_python_law_mistakes():
    _refused(M.RebindsV(), "never writes v[0, 1, 2]", "v[:] = ...")
    _refused(M.NoReturn(), "must return an integer status", "None")
    _refused(M.SixArguments(), "must take the 11 arguments")
    _refused(M.Raises(), "raised ValueError at t = 0: boom in my law")


def test_compile_errors_say_why():
    _refused(M.Typo(), "does not compile", "qdd")
    _refused(M.NoReturnCompiled(), "does not compile", "none to int64")
    _refused(M.ReturnsInt32(), "compiled to return int32")
    _refused(M.ReturnsAHalf(), "must return an integer status", "0.5")


def test_a_law_the_user_called_directly_first_still_runs_and_gives_the_same_trajectory():
    """Called directly (a user's unit test of the law), a compiled law is compiled lazily for the law's own
    argument types; one whose every return is ``return 0`` is then typed Literal[int](0), not int64. That is int64
    in compiled code, so it must run, and exactly as without the direct call; an int32 return still cannot."""
    @njit(cache=False)
    def fresh_pd(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):  # M.pd_law, as a function of its own
        okp, okd = int(cp[M.KP]), int(cp[M.KD])
        for i in range(q.shape[0]):
            v[i] = -cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i])
        return 0

    class CalledFirst(M.RightPD):
        law = staticmethod(fresh_pd)

    ctl = CalledFirst()
    cp, v = ctl.pack(3), np.zeros(3)
    assert fresh_pd(0.0, np.ones(3), np.zeros(3), np.zeros(0), np.zeros(3), np.zeros(3), np.zeros(3), cp, v,
                    np.zeros(0), np.zeros(0)) == 0
    (done,) = fresh_pd.overloads.values()
    assert str(done.signature.return_type) == "Literal[int](0)"  # the case this test is about
    a = sr.simulate(ROBOT, ctl, **RUN)
    b = sr.simulate(ROBOT, M.RightPD(), **RUN)
    assert a.status == b.status == "ok" and np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)
    _refused(M.ReturnsInt32(), "compiled to return int32")  # the negative control


def test_a_batch_variant_without_q0_is_a_config_error():
    with pytest.raises(sr.ConfigError, match="variant 1: q0 is required"):
        sr.simulate_batch([{"q0": RUN["q0"]}, {}], robot=ROBOT, controller=M.RightPD(), t_final=0.1)


def test_the_built_in_controllers_are_not_dry_run_and_a_checked_law_is_checked_once(monkeypatch):
    calls = []
    law = M.pd_numpy

    def counting(*a):
        calls.append(1)
        return law(*a)

    class Counted(M.RightPD):
        pass

    Counted.law = staticmethod(counting)
    sr.simulate(ROBOT, Counted(), q0=RUN["q0"], t_final=0.002, dt=1e-3)
    n_first = len(calls)
    sr.simulate(ROBOT, Counted(), q0=RUN["q0"], t_final=0.002, dt=1e-3)
    assert len(calls) - n_first == n_first - 2  # the second run: no dry-run calls (2 of the first were the dry run)
    before = set(contract._CHECKED)
    sr.simulate(ROBOT, sr.PD.default(ROBOT), **RUN)
    assert before == contract._CHECKED


def test_dopri5_says_a_nan_derivative_diverged_rather_than_a_step_too_small():
    class NaNAfter(M.DeclaredState):
        pass

    def law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
        v[:] = -400.0 * (q - qd) - 200.0 * (dq - dqd)
        dz[:] = np.nan if t > 0.05 else 0.0
        return 0

    NaNAfter.law = staticmethod(law)
    res = sr.simulate(ROBOT, NaNAfter(), q0=RUN["q0"], t_final=0.1, method="dopri5")
    assert res.status == "diverged" and "derivative was non-finite" in res.message
    ok = sr.simulate(ROBOT, M.DeclaredState(), q0=RUN["q0"], t_final=0.1, method="dopri5")
    assert ok.status == "ok"  # negative control: the same law with a finite dz


def test_plots_and_tables_use_the_controller_label():
    assert controller_label("pd") == "PD"
    assert controller_label(M.RightPD.type_name) == "my PD"
    local = type("ScriptPD", (M.RightPD,), {"__module__": "__main__", "label": sr.Controller.label})  # no label
    assert local.type_name == "__main__:ScriptPD"
    assert controller_label(local.type_name) == "ScriptPD"  # never "__MAIN__:..." (a legend drops a leading _)
    res = sr.simulate(ROBOT, local(), **RUN)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "No artists with labels found to put in legend" would fail
        fig = res.plot("errors")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("ScriptPD" in t for t in texts), texts


def test_the_error_figure_of_a_run_shorter_than_ts_ends_with_the_run():
    res = sr.simulate(ROBOT, sr.MBFT.paper(), q0=[0.2, 0.2, 0.2], t_final=1.0)
    fig = res.plot("errors")
    assert fig.axes[0].get_xlim()[1] < 2.0  # the funnel's Ts = 15 s is not drawn past the run's end


def _scenario(controller: str):
    """The shipped ``pd`` scenario with its ``[controller]`` table replaced by ``controller`` (TOML lines)."""
    raw = tomllib.loads(shipped_text("pd"))
    raw["controller"] = tomllib.loads(controller)
    return from_dict(raw, source="mine.toml")


def test_a_users_class_has_presets_in_scenario_files_like_the_built_in_ones():
    sc = _scenario('type = "mistakes:RightPD"\npreset = "default"\nwn = 3.0')
    want = M.RightPD.default(sc.robot, wn=3.0)
    assert np.array_equal(sc.controller.kp, want.kp) and np.array_equal(sc.controller.kd, want.kd)
    sc2 = _scenario('type = "mistakes:RightPD"\npreset = "default"\nkd = 5.0')  # a key overrides the preset's
    assert np.array_equal(sc2.controller.kd, [5.0]) and np.array_equal(sc2.controller.kp, M.RightPD.default(
        sc.robot).kp)
    with pytest.raises(sr.ConfigError, match=r"controller.preset: 'paper' is not a preset of RightPD; choose one "
                                             r"of default"):
        _scenario('type = "mistakes:RightPD"\npreset = "paper"')


@pytest.mark.parametrize(("controller", "message"), [
    ('type = "mistakes:RightPD"\nkp = [1.0, 2.0]', "controller.kp: has 2 entries, the robot has 3 coordinates"),
    ('type = "mistakes:RightPD"\nkp = true', "controller.kp: must be a number or a list of numbers, got True"),
    ('type = "mistakes:RightPD"\nkp = {a = 1}', "controller.kp: must be a number or a list of numbers, got a table"),
    ('type = "mistakes:RightPD"\nkp = -1.0', "controller.kp: must be positive definite"),
])
def test_a_users_parameters_from_a_scenario_file_are_errors_on_their_key(controller, message):
    with pytest.raises(sr.ConfigError) as info:
        _scenario(controller)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_validate_gain_and_per_joint_are_public():
    assert sr.validate_gain("ki", [0.0, 1.0], allow_zero=True).tolist() == [0.0, 1.0]
    with pytest.raises(sr.ConfigError, match="ki must be positive definite"):
        sr.validate_gain("ki", [0.0, 1.0])
    with pytest.raises(sr.ConfigError, match="semi-definite"):
        sr.validate_gain("ki", -1.0, allow_zero=True)
    with pytest.raises(sr.ConfigError, match="a boolean"):
        sr.validate_gain("kp", True)
    assert sr.validate_gain("kp", np.diag([1.0, 2.0])).tolist() == [1.0, 2.0]
    assert sr.per_joint("kp", sr.validate_gain("kp", 2.0), 3).tolist() == [2.0, 2.0, 2.0]
    with pytest.raises(sr.ConfigError, match="kp has 2 entries, the robot has 3 coordinates"):
        sr.per_joint("kp", sr.validate_gain("kp", [1.0, 2.0]), 3)


def _barrier_after(t_out: float) -> type[sr.Controller]:
    """The correct PD whose law reports a barrier violation (status 1) from t_out on."""
    def law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
        v[:] = -400.0 * (q - qd) - 200.0 * (dq - dqd)
        return 1 if t >= t_out else 0

    return type("Barrier", (M.RightPD,), {"law": staticmethod(law)})


@pytest.mark.parametrize(("t_out", "solver", "says"), [
    (0.0, {}, "the initial state is outside the barrier's feasible set"),
    (0.0, {"method": "dopri5"}, "the initial state is outside the barrier's feasible set"),
    (0.05, {"sample_period": 2e-3}, "the sampled controller found a barrier outside its feasible set"),
    (0.05, {}, "even at the smallest step dt_min"),  # rk4 without a hold: the guard did halve, to dt_min
])
def test_a_barrier_violation_says_where_it_happened(t_out, solver, says):
    res = sr.simulate(ROBOT, _barrier_after(t_out)(), q0=RUN["q0"], t_final=0.1, **solver)
    assert res.status == "left the funnel" and says in res.message, res.message
    assert res.status_time == pytest.approx(t_out, abs=2.1e-3)


def test_a_law_writing_into_its_inputs_is_refused():
    """q -= qd inside the law changed the plant (0.02 rad after 0.3 s) with status ok; qd = ... corrupted the
    recorded reference and so every metric. The correct law next to them runs (test above)."""
    _refused(M.WritesQ(), "writes into its input q")
    _refused(M.WritesQd(), "writes into its input qd")


def test_the_verdict_does_not_depend_on_what_ran_before():
    """The dry run is remembered per parameter vector too: Terms(50) is refused after Terms(4) ran, as alone."""
    assert sr.simulate(ROBOT, M.Terms(4), **RUN).status == "ok"
    _refused(M.Terms(50), "indexes past the end", "ws 4 (workspace_size(3))")


def test_from_dict_without_a_required_parameter_is_a_config_error():
    with pytest.raises(sr.ConfigError, match="missing 1 required positional argument: 'n'"):
        M.Terms.from_dict({})
