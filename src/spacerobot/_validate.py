"""Small validation helpers shared by the configuration objects.

They turn user input into read-only float64 arrays and raise :class:`~spacerobot.errors.ConfigError` with a
message that names the parameter and the rule it broke.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import inspect
import reprlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from .errors import ConfigError, UnknownKeywordError

ArrayLike = float | Sequence[float] | np.ndarray
_T = TypeVar("_T")
_F = TypeVar("_F", bound=Callable[..., Any])


def frozen(a: np.ndarray) -> np.ndarray:
    """Return ``a`` as a read-only C-contiguous float64 array (a copy, so the caller's array stays writable)."""
    out = np.array(a, dtype=np.float64, copy=True, order="C")
    out.setflags(write=False)
    return out


def _not_a_number(value: Any) -> str | None:
    """Why ``value`` is not plain numeric input (a boolean or a string, which NumPy and ``float`` would silently
    turn into numbers: ``True`` -> 1.0, ``"40"`` -> 40.0), or None. Scenario files refuse both; so does Python."""
    if value is None:  # NumPy would make it NaN, and the message "must be finite, got [nan]"
        return "a None"
    if isinstance(value, bool | np.bool_):
        return "a boolean"
    if isinstance(value, str | bytes):
        return "a string"
    if isinstance(value, complex | np.complexfloating):  # NumPy keeps the real part (ComplexWarning only)
        return "a complex number"
    if isinstance(value, np.ma.MaskedArray) and np.ma.is_masked(value):  # NumPy uses the masked values
        return "a masked array with masked entries"
    if isinstance(value, np.ndarray):
        return {"b": "a boolean array", "U": "an array of strings", "S": "an array of strings",
                "c": "a complex array", "O": _object_array(value)}.get(value.dtype.kind)
    if isinstance(value, list | tuple):
        for v in value:
            if type(v) is float or type(v) is int:  # the common case, without the checks above (bool is not int)
                continue
            why = _not_a_number(v)
            if why is not None:
                return f"{why} entry"
    return None


def _object_array(value: np.ndarray) -> str | None:
    """Why an object array is not numeric input (its first entry that is not), or None."""
    for v in value.flat:
        why = _not_a_number(v)
        if why is not None:
            return f"{why} entry"
    return None


def number_check(name: str, value: Any, what: str = "a number or a list of numbers") -> None:
    """A one-line ConfigError if ``value`` is a boolean or a string (or holds one): see :func:`_not_a_number`."""
    why = _not_a_number(value)
    if why is not None:
        raise ConfigError(f"{name} must be {what}, got {short_repr(value)}" + ("" if value is None else f" ({why})"))


_SHORT = reprlib.Repr()  #: one-line reprs of long inputs (attributes: Python 3.11's Repr takes no keywords)
_SHORT.maxlist = _SHORT.maxtuple = 8
_SHORT.maxstring = _SHORT.maxother = 60


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to one short line (a few entries of a long list; NumPy's line breaks joined), for
    messages."""
    return " ".join(_SHORT.repr(value).split())


def float_array(name: str, value: Any, what: str = "an array of numbers") -> np.ndarray:
    """``value`` as a float64 array (any shape), or a one-line ConfigError naming ``name``: a boolean or a string
    is not a number (:func:`number_check`), and neither is anything NumPy cannot turn into floats."""
    number_check(name, value, what)
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be {what}, got {short_repr(value)}") from None


def positive_int(name: str, value: Any) -> int:
    """``value`` as an int >= 1 (a Python or NumPy integer, not a boolean), or a one-line ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ConfigError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def vector(name: str, value: ArrayLike, size: int | None = None, *, broadcast: bool = True) -> np.ndarray:
    """Validate ``value`` as a finite real vector of length ``size`` (a scalar is broadcast if allowed)."""
    number_check(name, value)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number or a list of numbers, got {value!r}") from None
    if arr.ndim == 0:
        if size is None or not broadcast:
            arr = arr.reshape(1)
        else:
            arr = np.full(size, float(arr))
    if arr.ndim != 1:
        raise ConfigError(f"{name} must be a vector, got an array of shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise ConfigError(f"{name} must have {size} entries, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        raise ConfigError(f"{name} must be finite, got {arr.tolist()}")
    return frozen(arr)


def positive(name: str, value: ArrayLike, size: int | None = None) -> np.ndarray:
    """A finite vector whose every entry is > 0."""
    arr = vector(name, value, size)
    if (arr <= 0).any():
        raise ConfigError(f"{name} must be > 0 in every entry, got {arr.tolist()}")
    return arr


def nonnegative(name: str, value: ArrayLike, size: int | None = None) -> np.ndarray:
    """A finite vector whose every entry is >= 0."""
    arr = vector(name, value, size)
    if (arr < 0).any():
        raise ConfigError(f"{name} must be >= 0 in every entry, got {arr.tolist()}")
    return arr


def positive_scalar(name: str, value: float) -> float:
    """A finite number > 0."""
    number_check(name, value, "a number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x) or x <= 0:
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return x


def finite_scalar(name: str, value: float) -> float:
    """A finite number."""
    number_check(name, value, "a number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return x


def gain(name: str, value: ArrayLike, size: int, *, allow_zero: bool = False) -> np.ndarray:
    """A diagonal gain: a scalar, a vector of ``size`` entries, or a diagonal ``size`` x ``size`` matrix.

    Gains must be positive definite (semi-definite with ``allow_zero``); a full matrix that is not diagonal is
    rejected because every law here uses diagonal gains (the paper's K1..K4 are diagonal).
    """
    number_check(name, value, "a number, a list of numbers or a diagonal matrix")
    try:
        arr = np.asarray(value, dtype=np.float64) if not isinstance(value, np.ndarray) else value.astype(np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, a list of numbers or a diagonal matrix, got "
                          f"{short_repr(value)}") from None
    if arr.ndim == 2:
        if arr.shape != (size, size):
            raise ConfigError(f"{name} must be {size}x{size}, got shape {arr.shape}")
        if not np.allclose(arr, np.diag(np.diag(arr))):
            raise ConfigError(f"{name} must be diagonal (every gain here is diagonal), got {arr.tolist()}")
        arr = np.diag(arr)
    vec = vector(name, arr, size)
    if allow_zero and np.any(vec < 0):
        raise ConfigError(f"{name} must be positive semi-definite (every diagonal entry >= 0), got {vec.tolist()}")
    if not allow_zero and np.any(vec <= 0):
        raise ConfigError(f"{name} must be positive definite (every diagonal entry > 0), got {vec.tolist()}")
    return vec


def seed(name: str, value: object) -> int:
    """A random seed: an integer >= 0 (any size; NumPy's generators refuse negative ones), never a bool."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{name} must be an integer >= 0, got {value!r}")
    if value < 0:
        raise ConfigError(f"{name} must be an integer >= 0 (a random seed), got {int(value)}")
    return int(value)


def from_table(cls: type[_T], d: Any, nested: Mapping[str, Callable[[Any], Any]] | None = None) -> _T:
    """``cls(**d)`` for a configuration class's ``from_dict`` (the inverse of its ``to_dict``): a one-line
    ConfigError for anything but a dict, and for a missing or unknown key. ``nested`` maps a key whose value is a
    table of its own (not None) to the ``from_dict`` that rebuilds it."""
    if not isinstance(d, Mapping):
        raise ConfigError(f"{cls.__name__}.from_dict needs a dict (as to_dict writes), got {type(d).__name__}")
    kw = dict(d)
    for key, rebuild in (nested or {}).items():
        if kw.get(key) is not None:
            kw[key] = rebuild(kw[key])
    try:
        return cls(**kw)
    except ConfigError:
        raise
    except TypeError as exc:  # a required key left out
        raise ConfigError(f"{cls.__name__}: {exc}".replace(f"{cls.__name__}.__init__() ", "")
                          .replace("__init__() ", "")) from None


def import_class(path: str, base: type, what: str) -> type:
    """The class an import path ``"package.module:Class"`` names, checked to derive from ``base``; a one-line
    ConfigError saying which part failed otherwise (``what`` names the kind, e.g. "controller type")."""
    module, _, attr = path.partition(":")
    try:
        mod = importlib.import_module(module)
    except Exception as exc:  # ImportError, or any error raised while importing the user's module
        raise ConfigError(f"{what} {path!r}: cannot import module {module!r} ({type(exc).__name__}: {exc})") from exc
    except SystemExit as exc:  # sys.exit() at the module's top level: the command had exited 0, silently
        raise ConfigError(f"{what} {path!r}: importing module {module!r} called sys.exit({exc.code!r}); a module a "
                          "scenario names must define its classes, not run a script (put that under "
                          "if __name__ == \"__main__\":)") from None
    obj: Any = mod
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ConfigError(f"{what} {path!r}: module {module!r} has no {attr!r}")
    if not (isinstance(obj, type) and issubclass(obj, base)):
        raise ConfigError(f"{what} {path!r} is not a spacerobot {base.__name__} subclass")
    return obj


def did_you_mean(unknown: Sequence[str], names: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the first unknown keyword with a close match among ``names``, else ``""``."""
    for u in unknown:
        close = difflib.get_close_matches(u, names, n=1, cutoff=0.75)
        if close:
            return f" (did you mean {close[0]!r}?)"
    return ""


def check_call_keywords(fn: _F) -> _F:
    """Function decorator (a factory, a classmethod's function): an unknown keyword raises
    :class:`UnknownKeywordError` naming it, a close match and the keywords, as :func:`check_keywords` does for a
    constructor. A function that takes ``**kwargs`` passes them on to a checked constructor and is left as it is.
    """
    params = inspect.signature(fn).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return fn
    names = tuple(n for n, p in params.items() if n not in ("self", "cls") and p.kind in (
        inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY))
    allowed = frozenset(names)
    where = fn.__qualname__

    @functools.wraps(fn)
    def checked(*args: Any, **kwargs: Any) -> Any:
        if kwargs and not allowed.issuperset(kwargs):
            unknown = sorted(set(kwargs) - allowed)
            takes = f"the keywords are {list(names)}" if names else "it takes no keywords"
            raise UnknownKeywordError(f"{where}(): unknown keyword(s) {unknown}{did_you_mean(unknown, names)}; "
                                      f"{takes}")
        return fn(*args, **kwargs)

    return checked  # type: ignore[return-value]


def check_keywords(cls: type[_T]) -> type[_T]:
    """Class decorator: an unknown keyword to the constructor raises :class:`UnknownKeywordError` (a ConfigError
    and a TypeError) naming it and the constructor's keywords, instead of Python's bare TypeError.

    Apply it above ``@dataclass`` so that it wraps the generated ``__init__``. The check runs only when a call
    passes a keyword the constructor does not have, so a valid call costs one set difference.
    """
    init = cls.__init__
    params = inspect.signature(init).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        raise TypeError(f"check_keywords: {cls.__name__}.__init__ takes **kwargs; nothing to check")
    names = tuple(n for n, p in params.items() if n != "self" and p.kind in (
        inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY))
    allowed = frozenset(names)

    @functools.wraps(init)
    def checked_init(self: Any, *args: Any, **kwargs: Any) -> None:
        if kwargs and not allowed.issuperset(kwargs):
            unknown = sorted(set(kwargs) - allowed)
            raise UnknownKeywordError(f"{cls.__name__}: unknown keyword(s) {unknown}{did_you_mean(unknown, names)}; "
                                      f"the keywords are {list(names)}")
        init(self, *args, **kwargs)

    cls.__init__ = checked_init  # type: ignore[method-assign]
    return cls


def whole_multiple(value: float, step: float) -> bool:
    """True if ``value`` is ``k * step`` for a whole k >= 1, to a thousandth of one step in all (the rounding of
    decimal inputs such as 30 / 1e-4, or of a float32 step, never a sizeable part of a step: a tolerance that grew
    with k, as before, let 1,000,000 steps of 1.0000004 ms end at 1000.0004 s for t_final = 1000 s)."""
    n = value / step
    k = round(n)
    return k >= 1 and abs(n - k) <= 1e-3
