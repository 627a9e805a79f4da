"""What the simulator asks of a controller, checked once per run before anything is compiled or run.

A :class:`~spacerobot.control.base.Controller` is user code (docs/custom-controllers.md). The driver trusts the
sizes it declares: a compiled law that reads ``cp`` past the end of :meth:`~Controller.pack`'s array, or uses
``z``, ``dz`` or ``ws`` beyond :meth:`~Controller.state_size` and :meth:`~Controller.workspace_size`, reads other
memory, so the run says "ok" with a wrong trajectory that changes from run to run (Numba does not check bounds).
Two checks stand between such a mistake and a result:

* :func:`controller_parts` calls every method of the interface once and checks what it returns (an int >= 0,
  an array of the declared length, ...). A method that raises anything but a ConfigError (a NumPy broadcast
  ``ValueError`` from ``pack`` given a gain of the wrong length, a ``NotImplementedError``) becomes a one-line
  ConfigError naming the class and the method.
* :func:`dry_run` evaluates the law once, interpreted (the same source, run by Python with every compiled callee
  replaced by its own interpreted twin, :func:`spacerobot._jit.python_twin`), at the run's initial state (and
  a zero reference), on
  arrays of exactly the declared sizes. NumPy checks every index, so an out-of-bounds read or write is an
  ``IndexError`` here, reported with the sizes the controller declared. A write into an input (q, dq, z, the
  reference, cp: the simulator's own buffers, so such a write changes the plant or the record) is refused too.
  Its return value must be an integer
  status, and with status 0 it must have written every entry of ``v`` and ``dz`` in place; a plain Python law (the
  prototyping path) is also checked for its call signature and for any exception it raises. Only structural
  mistakes are reported: the outcome does not depend on the state's values, so the same controller is accepted
  or refused whatever the initial state (campaign draws, batch variants). The built-in controllers are not
  dry-run (their tests check them); the check runs once per law, sizes and parameter vector (a law may size a
  loop from its parameters).
"""

from __future__ import annotations

import hashlib
import inspect
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba.core import types
from numba.core.dispatcher import Dispatcher

from .._jit import python_twin
from .._validate import vector
from ..control.base import LAW_SIGNATURE, Controller
from ..errors import ConfigError
from ..result import state_label_problem


@dataclass(frozen=True)
class ControllerParts:
    """What a controller declares for m coordinates: packed parameters, state size, z(0), labels, scratch size."""

    cp: np.ndarray
    nz: int
    z0: np.ndarray
    labels: tuple[str, ...]
    nws: int


def _call(controller: Controller, method: str, m: int) -> Any:
    """``controller.<method>(m)``; anything but a ConfigError it raises becomes a one-line ConfigError."""
    try:
        return getattr(controller, method)(m)
    except ConfigError:
        raise
    except Exception as exc:  # a user's method: a NumPy broadcast error, NotImplementedError, a typo...
        raise ConfigError(f"{type(controller).__name__}.{method}({m}) failed: {type(exc).__name__}: "
                          f"{_one_line(exc)}") from exc  # chained: its traceback, for SPACEROBOT_DEBUG


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


def _size(controller: Controller, method: str, m: int) -> int:
    n = _call(controller, method, m)
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 0:
        raise ConfigError(f"{type(controller).__name__}.{method}({m}) must return an integer >= 0, got {n!r}")
    return int(n)


def _array(controller: Controller, method: str, m: int, length: int | None, what: str) -> np.ndarray:
    value = _call(controller, method, m)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{type(controller).__name__}.{method}({m}) must return an array of numbers, got "
                          f"{type(value).__name__}") from None
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        want = "a 1-d array" if length is None else f"{length} numbers ({what})"
        raise ConfigError(f"{type(controller).__name__}.{method}({m}) must return {want}, got shape {arr.shape}")
    return arr


def controller_parts(controller: Controller, m: int, z0: Any = None) -> ControllerParts:
    """Every part of the controller interface for m coordinates, checked (one-line ConfigErrors).

    ``z0``: an explicit initial state (``state_size(m)`` numbers) instead of :meth:`Controller.initial_state`.
    """
    _call(controller, "check_compatible", m)
    nz = _size(controller, "state_size", m)
    nws = _size(controller, "workspace_size", m)
    if z0 is None:
        z0 = _array(controller, "initial_state", m, nz, f"state_size({m}) = {nz}")
    else:
        z0 = vector("z0", z0, nz, broadcast=False)
    labels = _call(controller, "state_labels", m)
    labels = tuple(labels) if isinstance(labels, list | tuple) else labels
    if not isinstance(labels, tuple) or len(labels) != nz or not all(isinstance(s, str) for s in labels):
        raise ConfigError(f"{type(controller).__name__}.state_labels({m}) must return {nz} strings (state_size"
                          f"({m}) = {nz}), got {labels!r}")
    problem = state_label_problem(labels, m)
    if problem is not None:
        raise ConfigError(f"{type(controller).__name__}.state_labels({m}) {problem}")
    cp = np.ascontiguousarray(_array(controller, "pack", m, None, ""), dtype=np.float64)
    return ControllerParts(cp=cp, nz=nz, z0=np.asarray(z0, dtype=np.float64), labels=labels, nws=nws)


_SIGNATURE_TEXT = "law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int64"


def _compile_cause(exc: BaseException) -> str:
    """The line of a Numba compile error that says why (its first lines only name the compiler pass)."""
    text = str(exc)
    # Numba's words for an allocation without NRT: "NRT required but not enabled" (older), or the array
    # constructor's overload refusing to return a new array (0.60 and later)
    if "NRT required but not enabled" in text or "Only accept returning of array passed into the function" in text:
        return ("it allocates an array (np.empty, np.zeros, a slice copy, ...), which a law compiled with "
                "_nrt=False cannot: use the scratch ws (workspace_size) or leave _nrt out")
    skip = ("Failed in ", "During:", "File ", "- ", "raised from", "^", ">>>", "There are", "Rejected as",
            "With argument", "Overload in")
    for line in (ln.strip() for ln in text.splitlines()):
        if line and not line.startswith(skip) and not line.startswith("No implementation of function Function(") \
                and "Failed in nopython mode pipeline" not in line:  # a nested error's header names the pass only
            where = next((ln.strip() for ln in text.splitlines()
                          if ln.strip().startswith("File ") and "site-packages" not in ln), "")
            return line + (f" ({where.removeprefix('File ').rstrip(':')})" if where else "")
    return text.strip().splitlines()[0] if text.strip() else type(exc).__name__


def declared_law(controller: Controller) -> Any:
    """The class attribute ``law`` of the controller's class, unchecked (None if it has none)."""
    law = type(controller).__dict__.get("law") or getattr(type(controller), "law", None)
    return getattr(law, "__func__", law)  # a plain function assigned without staticmethod


def law_of(controller: Controller) -> Any:
    """The controller's law, checked: a compiled law must compile for :data:`LAW_SIGNATURE` (a one-line
    ConfigError that says why if not, e.g. the undefined name, or the value that cannot be returned as int64)."""
    name = type(controller).__name__
    law = declared_law(controller)
    if law is None or not callable(law):
        raise ConfigError(f"{name} has no law: set the class attribute law = staticmethod(compiled_or_python_"
                          "function)")
    if not isinstance(law, Dispatcher):
        return law
    head = f"{name}'s law does not compile for the law signature {_SIGNATURE_TEXT}"
    done = law.overloads.get(LAW_SIGNATURE.args)
    if done is not None:
        # called directly before (a user's unit test), the law was compiled lazily for these arguments: a law
        # whose every return is a literal (``return 0``) is then typed Literal[int], which is int64 in the
        # compiled code the driver calls (the same value, the same register); any other type is a mismatch
        if types.unliteral(done.signature.return_type) != LAW_SIGNATURE.return_type:
            raise ConfigError(f"{head}: it was compiled to return {done.signature.return_type}; declare int64 "
                              "or give no signature")
        return law
    if not getattr(law, "_can_compile", True):
        diff = ""
        for sig in law.signatures:
            bad = [(i, a) for i, (a, b) in enumerate(zip(sig, LAW_SIGNATURE.args, strict=False)) if a != b]
            if len(sig) != len(LAW_SIGNATURE.args):
                diff = f" (it takes {len(sig)} arguments, not 11)"
            elif bad:
                i, a = bad[0]
                diff = f" (argument {i + 1} is {a}, not {LAW_SIGNATURE.args[i]})"
            break
        raise ConfigError(f"{head}: it was compiled eagerly for other argument types only{diff}; declare exactly "
                          "int64(float64, float64[::1] x 10) or give no signature")
    try:
        law.compile(LAW_SIGNATURE)
    except Exception as exc:  # a TypingError or a signature mismatch: say why in one line
        raise ConfigError(f"{head}: {_compile_cause(exc)}") from None
    return law


_CHECKED: set[tuple[Any, ...]] = set()
_SENTINEL = -1.2345678901234567e300  #: a value no law computes: an entry of v that still holds it was not written


def _builtin(controller: Controller) -> bool:
    return type(controller).__module__.startswith("spacerobot.")


_INPUTS = ("q", "dq", "z", "qd", "dqd", "ddqd", "cp")  #: the law's input arrays, in its argument order


def guarded_python_law(controller: Controller, law: Any) -> Any:
    """A plain Python law as the interpreted driver calls it, checked at every call, not only at t = 0
    (:func:`dry_run`): its inputs are read-only while it runs, so a write is a one-line ConfigError naming the input
    and the time (it changed the plant's state or the recorded reference, and the run went on "ok"), and an
    exception it raises is a one-line ConfigError naming the law and the time (not an "internal error")."""
    name = type(controller).__name__

    def call(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):  # the law's own signature
        arrays = (q, dq, z, qd, dqd, ddqd, cp)
        writable = [a.flags.writeable for a in arrays]
        for a in arrays:
            a.flags.writeable = False
        try:
            return law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
        except ConfigError:
            raise
        except Exception as exc:  # the user's code: named, with the time
            if isinstance(exc, ValueError) and "read-only" in str(exc) and _fine_on_copies(law, t, arrays, v, dz, ws):
                raise ConfigError(f"{name}'s law writes into one of its inputs ({', '.join(_INPUTS)}) at t = "
                                  f"{t:.6g} s: they are the simulator's own state, reference and parameters; "
                                  "compute into locals or the scratch ws instead") from exc
            raise ConfigError(f"{name}'s law raised {type(exc).__name__} at t = {t:.6g} s: {_one_line(exc)}"
                              ) from exc
        finally:
            for a, w in zip(arrays, writable, strict=True):
                if w:
                    a.flags.writeable = True

    return call


def _fine_on_copies(law: Any, t: float, inputs: tuple[np.ndarray, ...], v: np.ndarray, dz: np.ndarray,
                    ws: np.ndarray) -> bool:
    """True if the law runs on writable copies of its inputs: its read-only refusal was one of the inputs (not an
    array of the user's own). The run is stopping anyway; the outputs it writes here are thrown away."""
    try:
        with np.errstate(all="ignore"):
            law(t, *(np.array(a) for a in inputs), v.copy(), dz.copy(), ws.copy())
    except Exception:  # the same refusal (or another error) on copies: not ours
        return False
    return True


def dry_run(controller: Controller, law: Any, m: int, parts: ControllerParts, q0: np.ndarray,
            dq0: np.ndarray) -> None:
    """Evaluate ``law`` once, interpreted, at (t = 0, q0, dq0, z0, a zero reference) on exactly sized arrays.

    Raises a one-line ConfigError for a structural mistake (see the module docstring): an index past an array's
    declared size, a write into an input, a return value that is not an integer, entries of ``v`` or ``dz`` never
    written;
    for a plain Python law also a call that fails. Anything else a compiled law's interpreted twin raises is left
    to the compiled run (some Numba code is not valid Python). Skipped for the built-in controllers; runs once per
    (law, m, sizes, parameter vector).
    """
    if _builtin(controller):
        return
    # the parameters are part of the key: a law may size its loops from cp (a number of terms), so the same law
    # and sizes can be fine with one parameter vector and read past ws with another
    key = (law, m, hashlib.blake2b(parts.cp.tobytes(), digest_size=16).digest(), parts.nz, parts.nws)
    if key in _CHECKED:
        return
    compiled = isinstance(law, Dispatcher)
    # a zero reference: the checks are structural, and evaluating the reference here would compile its evaluator
    # (seconds, on a cold cache) in every process that runs a user's law
    ref = (np.zeros(m), np.zeros(m), np.zeros(m))
    fn = python_twin(law) if compiled else law
    name = type(controller).__name__
    sizes = (f"cp has {parts.cp.shape[0]} entries (pack({m})), z and dz {parts.nz} (state_size({m})), ws "
             f"{parts.nws} (workspace_size({m})), q, dq, qd, dqd, ddqd and v {m}")
    if not compiled:
        try:
            inspect.signature(fn).bind(*range(11))
        except TypeError as exc:
            raise ConfigError(f"{name}'s law must take the 11 arguments (t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws): "
                              f"{exc}") from None
        except ValueError:  # no signature to read (a builtin): let the call decide
            pass
    inputs = {"q": q0, "dq": dq0, "z": parts.z0, "qd": ref[0], "dqd": ref[1], "ddqd": ref[2], "cp": parts.cp}

    def call(fill: float, read_only: tuple[str, ...] = tuple(inputs)) -> tuple[Any, np.ndarray, np.ndarray]:
        """The law on fresh arrays: inputs read-only (those named), outputs prefilled with ``fill``."""
        given = {k: np.array(a, dtype=np.float64) for k, a in inputs.items()}
        for k in read_only:
            given[k].setflags(write=False)
        v = np.full(m, fill)
        dz = np.full(parts.nz, fill)
        with np.errstate(all="ignore"):
            status = fn(0.0, given["q"], given["dq"], given["z"], given["qd"], given["dqd"], given["ddqd"],
                        given["cp"], v, dz, np.full(parts.nws, np.nan))
        return status, v, dz

    def read_only_refusal(exc: BaseException) -> bool:
        return isinstance(exc, ValueError) and "read-only" in str(exc)

    outs = []
    for fill in (np.nan, _SENTINEL):
        try:
            outs.append(call(fill))
        except IndexError as exc:
            raise ConfigError(f"{name}'s law indexes past the end of an array ({_one_line(exc)}): {sizes}. "
                              "A compiled law would read or write other memory there and give a wrong result "
                              "that changes from run to run") from None
        except Exception as exc:
            if read_only_refusal(exc):
                written = []  # which inputs: each one read-only in turn (a write of the same value counts too)
                for k in inputs:
                    try:
                        call(fill, (k,))
                    except Exception as again:  # only the read-only refusals are asked about here
                        if read_only_refusal(again):
                            written.append(k)
                raise ConfigError(f"{name}'s law writes into its input {', '.join(written) or '(one of them)'}: "
                                  "the inputs are the simulator's own state, reference and parameters (a write "
                                  "changes the plant, the recorded reference or the gains); compute into locals or "
                                  "the scratch ws instead") from None
            if compiled:
                _CHECKED.add(key)  # not valid Python, say: the compiled run is the judge (and this is not retried)
                return
            raise ConfigError(f"{name}'s law raised {type(exc).__name__} at t = 0: {_one_line(exc)}") from None
    status = outs[0][0]
    integral = isinstance(status, int | np.integer) or (compiled and isinstance(status, float)
                                                         and status.is_integer())
    if isinstance(status, bool) or not integral:
        raise ConfigError(f"{name}'s law must return an integer status (0: ok, 1: a barrier is outside its set), "
                          f"got {status!r}")
    unwritten = [i for i in range(m) if np.isnan(outs[0][1][i]) and outs[1][1][i] == _SENTINEL]
    if int(status) == 0 and unwritten:
        raise ConfigError(f"{name}'s law never writes v{unwritten}: write the command into the array it is given "
                          "(v[:] = ... or v[i] = ...; v = ... only rebinds the name)")
    unwritten = [i for i in range(parts.nz) if np.isnan(outs[0][2][i]) and outs[1][2][i] == _SENTINEL]
    if int(status) == 0 and unwritten:
        raise ConfigError(f"{name}'s law never writes dz{unwritten}: write the derivative of every state entry "
                          f"(state_size({m}) = {parts.nz}) into the array it is given at every call, 0.0 for one that "
                          "does not change (an entry not written keeps whatever the last call left there)")
    _CHECKED.add(key)
