"""Every public configuration class refuses an unknown keyword with one line naming it and the keywords there
are (``UnknownKeywordError``: a ConfigError and a TypeError), python-control's rule, instead of Python's bare
"unexpected keyword argument"."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

import spacerobot as sr
from spacerobot._validate import check_keywords
from spacerobot.control.funnel import Funnel
from spacerobot.errors import UnknownKeywordError

#: the configuration classes a user constructs: every public class of the package that takes keywords
CONFIG_CLASSES = sorted(
    {obj for name in sr.__all__ if inspect.isclass(obj := getattr(sr, name))
     and not issubclass(obj, BaseException | Warning) and name not in {"Controller", "Reference", "Status",
                                                                        "SimulationResult", "BatchResult", "Layout"}}
    | {Funnel}, key=lambda c: c.__name__)


def test_the_list_holds_every_built_in_controller_and_reference() -> None:
    names = {c.__name__ for c in CONFIG_CLASSES}
    assert {"PD", "SMC", "PNN", "MBFT", "NNFT", "OpenLoop", "Robot", "Actuator", "SolverOptions", "Funnel",
            "SumOfSines", "Quintic", "Sampled", "QuinticHermite", "TaskSpaceReference", "Environment"} <= names


@pytest.mark.parametrize("cls", CONFIG_CLASSES, ids=lambda c: c.__name__)
def test_an_unknown_keyword_is_one_line_naming_it_and_the_keywords(cls) -> None:
    with pytest.raises(UnknownKeywordError) as info:
        cls(bogus_key=1)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{cls.__name__}: unknown keyword(s) ['bogus_key']; the keywords are [")
    first = next(n for n in inspect.signature(cls).parameters if n != "self")
    assert repr(first) in msg  # the real keywords are listed
    assert isinstance(info.value, sr.ConfigError) and isinstance(info.value, TypeError)


def test_the_paper_presets_pass_their_changes_through_the_same_check() -> None:
    with pytest.raises(UnknownKeywordError, match=r"^MBFT: unknown keyword\(s\) \['K5'\]"):
        sr.MBFT.paper(K5=1.0)
    assert sr.MBFT.paper(K1=3.0).K1.tolist() == [3.0]  # a known one still works


def test_negative_control_an_undecorated_dataclass_gives_the_bare_type_error() -> None:
    @dataclasses.dataclass(frozen=True)
    class Plain:
        a: float = 1.0

    with pytest.raises(TypeError) as info:
        Plain(bogus_key=1)
    assert not isinstance(info.value, UnknownKeywordError)
    assert isinstance(check_keywords(Plain)(a=2.0), Plain)
    with pytest.raises(UnknownKeywordError):
        Plain(bogus_key=1)


def test_a_typo_in_a_simulate_keyword_names_the_close_match_and_every_keyword() -> None:
    robot = sr.Robot.paper()
    with pytest.raises(UnknownKeywordError) as info:
        sr.simulate(robot, sr.PD.default(robot), q0=[0.0, 0.0, 0.0], t_final=0.1, actuators=sr.Actuator())
    msg = str(info.value)
    assert msg.startswith("simulate(): unknown keyword(s) ['actuators'] (did you mean 'actuator'?); its keywords "
                          "are ['robot', 'controller', 'reference', 'q0'")
    assert "'environment'" in msg and "the solver options ['t_final', 'dt'" in msg and "\n" not in msg
    with pytest.raises(UnknownKeywordError, match=r"^PD: unknown keyword\(s\) \['kdd'\] \(did you mean 'kd'\?\)"):
        sr.PD(kp=1.0, kd=1.0, kdd=2.0)
    with pytest.raises(UnknownKeywordError, match=r"^PD: unknown keyword\(s\) \['zeta'\]; the keywords"):
        sr.PD(kp=1.0, kd=1.0, zeta=2.0)  # nothing close: no guess


@pytest.mark.parametrize(("call", "words"), [
    (lambda: sr.PD.default(sr.Robot.paper(), wnn=3.0), "PD.default(): unknown keyword(s) ['wnn'] (did you mean 'wn'?)"),
    (lambda: sr.Disturbance.constant(torqe=1.0), "Disturbance.constant(): unknown keyword(s) ['torqe'] (did you "
                                                 "mean 'torque'?)"),
    (lambda: sr.Disturbance.band_limited(1.0, bandwith=1.0, seed=1), "(did you mean 'bandwidth'?)"),
    (lambda: sr.Sinusoid(amplitud=1.0), "Sinusoid(): unknown keyword(s) ['amplitud'] (did you mean 'amplitude'?)"),
    (lambda: sr.Funnel.paper(TS=3.0), "Funnel.paper(): unknown keyword(s) ['TS']; it takes no keywords"),
    (lambda: sr.Actuator.paper(saturaton=3.0), "Actuator.paper(): unknown keyword(s) ['saturaton']"),
    (lambda: sr.Robot.paper().replace(mases=[1.0, 2.0, 3.0]), "unknown Robot parameter(s) ['mases'] (did you mean "
                                                             "'masses'?)"),
    (lambda: sr.MBFT.paper().replace(K33=1.0), "unknown MBFT parameter(s) ['K33'] (did you mean 'K3'?)"),
    (lambda: sr.SolverOptions(t_final=1.0).replace(t_finall=2.0), "(did you mean 't_final'?)"),
    (lambda: sr.simulate_batch([{"q0": [0.0, 0.0, 0.0]}], robot=sr.Robot.paper(), controller=sr.OpenLoop.zero(),
                               t_final=0.01, actuators=sr.Actuator()),
     "unknown simulate_batch argument(s) ['actuators'] (did you mean 'actuator'?)"),
], ids=["PD.default", "constant", "band_limited", "Sinusoid", "Funnel.paper", "Actuator.paper", "Robot.replace",
        "MBFT.replace", "SolverOptions.replace", "simulate_batch"])
def test_factories_presets_and_replace_name_an_unknown_keyword_too(call, words) -> None:
    with pytest.raises(UnknownKeywordError) as info:
        call()
    assert words in str(info.value) and "\n" not in str(info.value)


def _public_functions() -> list[tuple[str, object]]:
    """Every public function and class-level factory of the package's namespaces, and the methods a user calls on
    a result, a robot, a scenario, a funnel law and a funnel (the Controller interface's methods, which a user's
    class overrides and the simulator calls with m, are left out)."""
    from spacerobot import animation, plotting, scenarios
    from spacerobot.model import kinematics

    out: list[tuple[str, object]] = []
    for prefix, mod in (("sr", sr), ("kinematics", kinematics), ("animation", animation), ("plotting", plotting)):
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name, None)
            if inspect.isfunction(obj):
                out.append((f"{prefix}.{name}", obj))
            elif inspect.isclass(obj) and not issubclass(obj, BaseException | Warning):
                out += [(f"{prefix}.{name}.{a}", getattr(obj, a)) for a, v in vars(obj).items()
                        if not a.startswith("_") and isinstance(v, classmethod | staticmethod)]
    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.PD.default(robot), q0=[0.1, 0.1, 0.1], t_final=0.01)
    for label, obj, names in (
            ("result", res, ("disturbance_torque", "save", "to_dataframe", "weights", "plot", "metrics")),
            ("robot", robot, ("angular_momentum", "body_positions", "coriolis_matrix", "energy_coefficients",
                              "forward_dynamics", "kinetic_energy", "mass_matrix", "to_dict")),
            ("scenario", scenarios.load_shipped("pd"), ("has", "override", "to_toml", "simulate")),
            ("mbft", sr.MBFT.paper(), ("fixed_time_bound", "gains", "internal_signals", "virtual_control",
                                       "replace")),
            ("funnel", sr.MBFT.paper().funnel, ("barrier", "bounds", "contains", "half_rise_time", "xi", "xi_dot"))):
        out += [(f"{label}.{n}", getattr(obj, n)) for n in names if callable(getattr(obj, n, None))]
    return out


def test_every_public_function_and_method_names_an_unknown_keyword() -> None:
    """43 public functions and factories (the kinematics, the animation, every from_dict, tune, run_campaign, ...)
    and most methods of a result, a robot and a scenario gave Python's bare "unexpected keyword argument" where
    simulate, plot and the constructors name it with the valid keywords (python-control's rule)."""
    bare = []
    for name, fn in _public_functions():
        try:
            fn(bogus_key=1)
        except UnknownKeywordError as exc:
            assert "bogus_key" in str(exc) and "\n" not in str(exc), (name, exc)
        except TypeError as exc:
            if "bogus_key" in str(exc):
                bare.append(name)
        except Exception:  # the keyword was accepted, and a later check (a missing argument) failed
            pass
    assert bare == []
    assert len(_public_functions()) > 100  # the list is not empty by mistake


def test_negative_control_an_undecorated_function_gives_the_bare_type_error() -> None:
    def plain(x: int = 0) -> int:
        return x

    with pytest.raises(TypeError) as info:
        plain(bogus_key=1)  # type: ignore[call-arg]
    assert not isinstance(info.value, UnknownKeywordError)
