"""The outcome of one simulation: arrays, a status, conversion to tables, lossless files and plots.

Compute first, plot second (python-control style): ``res = simulate(...)``, then ``res.plot()``. A result is
immutable: its arrays are read-only (``res.q[0, 0] = 1`` raises ``ValueError``; copy with ``np.array(res.q)``).
"""

from __future__ import annotations

import json
import os
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._files import atomic_write
from ._validate import check_call_keywords
from .errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Sequence

    import pandas as pd
    from matplotlib.figure import Figure

    from .control.funnel import Funnel

_ARRAYS = ("t", "q", "dq", "z", "qd", "dqd", "ddqd", "v", "tau")
FILE_FORMAT = "spacerobot-result-1"


def coordinate_names(m: int) -> list[str]:
    """Names of the generalised coordinates: base, joint1, ..., joint n."""
    return ["base"] + [f"joint{i}" for i in range(1, m)]


_TABLE_SIGNALS = ("q", "dq", "qd", "dqd", "ddqd", "e", "de", "v", "tau")


def table_columns(m: int) -> list[str]:
    """The columns :meth:`SimulationResult.to_dataframe` writes before the controller's states: ``t``, then
    ``q_base``, ``q_joint1``, ... for each of q, dq, qd, dqd, ddqd, e, de, v, tau (in that order)."""
    return ["t"] + [f"{key}_{name}" for key in _TABLE_SIGNALS for name in coordinate_names(m)]


def table_dict(t: np.ndarray, signals: dict[str, np.ndarray], z: np.ndarray,
               state_labels: Sequence[str]) -> dict[str, np.ndarray]:
    """The columns of :meth:`SimulationResult.to_dataframe` for one run, in order: ``t``, the
    :func:`table_columns` of ``signals`` (each (N, m), keyed by q, dq, qd, dqd, ddqd, e, de, v, tau), then one
    column per controller state, named by ``state_labels`` (``z0``, ``z1``, ... if there are none)."""
    m = signals["q"].shape[1]
    cols: dict[str, np.ndarray] = {"t": t}
    for key in _TABLE_SIGNALS:
        for j, name in enumerate(coordinate_names(m)):
            cols[f"{key}_{name}"] = signals[key][:, j]
    labels = tuple(state_labels) or tuple(f"z{i}" for i in range(z.shape[1]))
    problem = state_label_problem(labels, m)
    if problem is not None:  # simulate() refuses such labels: a result from elsewhere (an edited file)
        raise ConfigError(f"this result's state labels {problem}: rename them to tabulate it")
    for j, name in enumerate(labels):
        cols[name] = z[:, j]
    return cols


def state_label_problem(labels: tuple[str, ...], m: int) -> str | None:
    """Why ``labels`` cannot name the controller's state columns of a result table (None if they can): each
    must be distinct and none may be one of :func:`table_columns` (it would overwrite that column)."""
    repeated = sorted(s for s, n in Counter(labels).items() if n > 1)
    clash = sorted(set(labels) & set(table_columns(m)))
    if repeated:
        return f"repeat {repeated} (each names its own column of the result table)"
    if clash:
        return f"include {clash}, which the result table already has (t, q_base, e_joint1, ...)"
    return None


def read_only_fields(obj: Any, names: tuple[str, ...]) -> None:
    """Replace each named array field of the frozen dataclass ``obj`` by a read-only view of it (nothing is
    copied; the caller's own array keeps its flags)."""
    for k in names:
        a = np.asarray(getattr(obj, k)).view()
        a.setflags(write=False)
        object.__setattr__(obj, k, a)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Recorded closed-loop trajectory (units: s, rad, rad/s, rad/s^2, N m).

    Attributes:
        t: (N,) record times.
        q, dq: (N, m) plant state; qd, dqd, ddqd: (N, m) reference.
        z: (N, nz) controller internal state (e.g. NN weights).
        v: (N, m) the command at the actuator's input (before its dead zone and saturation): the law at the
            recorded state for a continuous controller; with ``sample_period``, the command of the latest sample
            (held); with an input delay of k samples (``Environment(delay_samples=k)``), the command as it reaches
            the actuator, i.e. the one the law computed k samples earlier, v(t_j+k) = law(t_j), and zeros before
            the first one arrives (t < k T). It is then *not* what the law computed at the record time (that is
            not recorded). tau: (N, m) actuator torque, tau = actuator(v) (after the dead zone and saturation).
            An external disturbance d(t) (``meta["environment"]``) acts besides it: the torque on the robot is
            tau + d.
        status: "ok", "diverged", "left the funnel", "step size too small" or "too many steps".
        status_time: time at which the run stopped [s] (t_final if it completed).
        message: a sentence saying what happened (empty when ok).
        stats: integrator counts (n_steps, n_rejected, n_rhs).
        meta: JSON-able description of the run (robot, controller, reference, settings).

    Every array is read-only (a read-only view: the arrays you passed in keep their own flags).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    z: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    ddqd: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    status: str = "ok"
    status_time: float = float("nan")
    message: str = ""
    stats: dict[str, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    state_labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        read_only_fields(self, _ARRAYS)
        object.__setattr__(self, "state_labels", tuple(self.state_labels))

    @property
    def ok(self) -> bool:
        """True if the run reached t_final."""
        return self.status == "ok"

    @property
    def e(self) -> np.ndarray:
        """Tracking error e1 = q - q_d [rad] (read-only)."""
        return _read_only(self.q - self.qd)

    @property
    def de(self) -> np.ndarray:
        """Error rate dq - dq_d [rad/s] (read-only)."""
        return _read_only(self.dq - self.dqd)

    @property
    def funnel(self) -> Funnel | None:
        """The funnel of the run's controller (from ``meta["controller"]["funnel"]``), or None if it has none."""
        d = self.meta.get("controller", {}).get("funnel") if isinstance(self.meta, dict) else None
        if not isinstance(d, dict):
            return None
        from .control.funnel import Funnel

        return Funnel.from_dict(d)

    @check_call_keywords
    def disturbance_torque(self) -> np.ndarray:
        """The external disturbance d(t) at the record times, (N, m) [N m]; zeros if the run had none.

        Rebuilt from ``meta["environment"]`` (the torque on the robot is ``tau + d``; ``tau`` is the actuator's).
        A result without that record (built by hand, or edited) is a ConfigError, not zeros.
        """
        from .environment import Disturbance  # here: result is imported below the model layers

        if "environment" not in self.meta:
            if "settings" not in self.meta:
                raise ConfigError("this result has no meta record of its inputs, so its disturbance is unknown")
            return np.zeros_like(self.tau)
        d = self.meta["environment"].get("disturbance")
        if d is None:
            return np.zeros_like(self.tau)
        return Disturbance.from_dict(d).evaluate(self.t, self.n_dof)

    @check_call_keywords
    def weights(self) -> np.ndarray | None:
        """The controller state as NN weights, shape (N, n_nodes, m) [N m], or None if the run has no weights.

        The NN controllers label their state ``W[node,joint]``; any other state layout is not treated as weights.
        """
        labels, m, nz = self.state_labels, self.n_dof, self.z.shape[1]
        if not labels or nz == 0 or nz % m or len(labels) != nz or not all(lab.startswith("W[") for lab in labels):
            return None
        n_nodes = nz // m
        W = np.full((self.z.shape[0], n_nodes, m), np.nan)
        for col, lab in enumerate(labels):
            try:
                a, b = (int(x) for x in lab[2:-1].split(","))
            except ValueError:
                return None
            if not (0 <= a < n_nodes and 0 <= b < m):
                return None
            W[:, a, b] = self.z[:, col]
        if np.isnan(W).any():
            return None
        return _read_only(W)

    @property
    def n_dof(self) -> int:
        return self.q.shape[1]

    @property
    def names(self) -> list[str]:
        return coordinate_names(self.n_dof)

    def __repr__(self) -> str:
        label = self.meta.get("controller", {}).get("type", "?")
        return (f"SimulationResult(controller={label!r}, status={self.status!r}, "
                f"t=[{self.t[0]:.3g}, {self.t[-1]:.3g}] s, {self.t.shape[0]} records)")

    # -- tables ----------------------------------------------------------------------------------------
    @check_call_keywords
    def to_dataframe(self) -> pd.DataFrame:
        """One row per record time; columns ``q_base``, ``dq_joint1``, ``e_base``, ``v_...``, ``tau_...``, ``z..``."""
        import pandas as pd

        df = pd.DataFrame(table_dict(self.t, {key: getattr(self, key) for key in _TABLE_SIGNALS}, self.z,
                                     self.state_labels))
        df.attrs["status"] = self.status
        return df

    # -- files -----------------------------------------------------------------------------------------
    @check_call_keywords
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write every array and the metadata to ``path`` (.npz), losslessly, compressed and atomically.

        A path that does not end in ``.npz`` gets it appended (``"run"`` -> ``run.npz``, ``"run.dat"`` ->
        ``run.dat.npz``), as NumPy does; the path written is returned, and :meth:`load` accepts the same name.

        The arrays are stored bit for bit (``np.savez_compressed``: deflate, lossless). The file is written
        beside its destination and renamed into place, so an existing file is never left half-written. An
        existing file is replaced only if it is a spacerobot result itself: anything else there (a folder, the
        user's own data) is a ConfigError, and stays as it was.
        """
        p = result_path(path)
        if p.is_dir():
            raise ConfigError(f"cannot save the result to {p}: it is a folder (give a file name, e.g. "
                              f"{p / 'result.npz'})")
        if p.exists():
            try:
                SimulationResult.load(p)
            except ConfigError:
                raise ConfigError(f"refusing to overwrite {p}: it is not a spacerobot result file (move it, or save "
                                  "under another name)") from None
        header = {
            "format": FILE_FORMAT,
            "status": self.status,
            "status_time": self.status_time,
            "message": self.message,
            "stats": self.stats,
            "meta": self.meta,
            "state_labels": list(self.state_labels),
        }
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        atomic_write(p, lambda fh: np.savez_compressed(fh, header=np.array(json.dumps(header)), **arrays))
        return p

    @classmethod
    @check_call_keywords
    def load(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Read a file written by :meth:`save` (compressed, or uncompressed as written before 0.2).

        ``path`` may be given as it was to :meth:`save`: without ``.npz``, the name ``save`` wrote is read if
        ``path`` itself does not exist. A missing file, or one that is not a result (a scenario TOML, another
        archive), raises a one-line ``ConfigError`` saying what to pass instead. Nothing is ever unpickled.
        """
        p = Path(path)
        if not p.is_file():
            if p.is_dir() and (not p.name or not result_path(p).is_file()):  # ".", "/" have no name to extend
                hint = f"; pass {p / 'result.npz'}" if (p / "result.npz").is_file() else ""
                raise ConfigError(f"{p} is a folder, not a result file{hint}")
            written = result_path(p)
            if written != p and written.is_file():
                p = written
            else:
                tried = f" (nor {written})" if written != p else ""
                raise ConfigError(f"no result file at {p}{tried}")
        _check_is_archive(p)
        try:
            # the file opened here, not by np.load: NumPy leaves its own handle open when the archive is damaged
            with open(p, "rb") as fh, np.load(fh, allow_pickle=False) as data:
                if "header" not in data.files:
                    raise ConfigError(f"{p} is a NumPy .npz archive but not a spacerobot result file (it has no "
                                      f"header; results are written by `spacerobot run` or SimulationResult.save)")
                header = json.loads(str(data["header"]))
                arrays = {k: np.array(data[k]) for k in _ARRAYS}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # JSONDecodeError: ValueError
            if isinstance(exc, ConfigError):
                raise
            # NumPy's refusal of object arrays suggests allow_pickle=True: never pass that advice on
            detail = "it holds pickled Python objects, which are never loaded" if "pickle" in str(exc) else str(exc)
            raise ConfigError(f"{p} is not a spacerobot result file ({detail})") from None
        if not isinstance(header, dict) or header.get("format") != FILE_FORMAT:
            found = header.get("format") if isinstance(header, dict) else None
            raise ConfigError(f"{p} has format {found!r}, expected {FILE_FORMAT!r}")
        from .sim.status import Status  # here: sim/__init__ imports this module

        try:
            return cls(**arrays, status=Status(header["status"]), status_time=float(header["status_time"]),
                       message=header["message"], stats=header["stats"], meta=header["meta"],
                       state_labels=tuple(header["state_labels"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{p} has a damaged header ({exc!r})") from None

    # -- plots -----------------------------------------------------------------------------------------
    def plot(self, kind: str = "tracking", *, funnel: Any = None, ax: Any = None,
             coordinates: Sequence[int | str] | int | str | None = None, title: str | None = None,
             limit: float | None = None, **unknown: Any) -> Figure:
        """Plot the run and return a Matplotlib Figure (not registered with pyplot; see :mod:`spacerobot.plotting`).

        Args:
            kind: "tracking" (q against q_d), "errors" (e1 with the funnel), "command" (v and tau, the peak),
                "weights" (NN weights) or "states" (the controller's internal state).
            funnel: for "errors": None = the controller's own funnel (:attr:`funnel`; none for PD, SMC, PNN),
                False = no funnel, or any funnel to draw.
            ax: None (a new figure, one panel per coordinate), one Axes (every coordinate in that panel) or a
                sequence of axes, one per coordinate (``weights``: norms and weights).
            coordinates: the coordinates to draw, by index or name ("base", "joint1", ...); default all.
            title: the figure's title (default: controller and kind); not set when ``ax`` is given.
            limit: for "command": an actuator limit to draw [N m].

        To compare several runs in one figure use :func:`spacerobot.plotting.overlay`. Any other keyword is an
        UnknownKeywordError (a ConfigError) listing the valid ones.
        """
        from .plotting import plot_result

        return plot_result(self, kind, funnel=funnel, ax=ax, coordinates=coordinates, title=title, limit=limit,
                           **unknown)


    def animate(self, path: str | os.PathLike[str], **options: Any) -> Path:
        """Write an MP4 or GIF of the motion to ``path``; options as :func:`spacerobot.animation.animate`."""
        from .animation import animate

        return animate(self, path, **options)


def result_path(path: str | os.PathLike[str]) -> Path:
    """The file :meth:`SimulationResult.save` writes for ``path``: ``path`` itself if it ends in ``.npz``, else
    ``path`` with ``.npz`` appended."""
    p = Path(path)
    if p.suffix == ".npz":
        return p
    return p.with_suffix(p.suffix + ".npz") if p.suffix else p.with_suffix(".npz")


def _check_is_archive(p: Path) -> None:
    """A one-line ConfigError unless ``p`` starts like a zip archive (every result file is one), saying what the
    file looks like and what to pass instead."""
    try:
        with p.open("rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise ConfigError(f"cannot read {p}: {exc.strerror or exc}") from None
    if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):  # a zip archive (or an empty one)
        return
    want = "a result is the result.npz that `spacerobot run` writes (or SimulationResult.save)"
    if not head:
        raise ConfigError(f"{p} is empty, not a spacerobot result file; {want}")
    if head.startswith(b"\x93NUMPY"):
        raise ConfigError(f"{p} is a single NumPy array (.npy), not a spacerobot result file; {want}")
    if p.suffix.lower() == ".toml" or _looks_like_toml(head):
        raise ConfigError(f"{p} is a TOML file (a scenario?), not a spacerobot result: run it first with "
                          f"`spacerobot run {p} --out DIR`, then pass DIR (or DIR/result.npz)")
    raise ConfigError(f"{p} is not a spacerobot result file (not a .npz archive); {want}")


def _looks_like_toml(head: bytes) -> bool:
    import tomllib

    try:
        return bool(tomllib.loads(head.decode("utf-8")))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
