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
