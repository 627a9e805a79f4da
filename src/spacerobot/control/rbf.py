"""Gaussian radial-basis-function network used by NNFT (eq. 4-5, 29) and PNN.

``s_j(Z) = exp(-|Z - c_j|^2 / b_j^2)`` for nodes j = 1..N, with the input Z assembled from signals of the
closed loop (each a vector of m entries):

=========  ==========================================
code       signal
=========  ==========================================
``q``      generalised coordinates [rad]
``dq``     their rates [rad/s]
``e``      tracking error e1 = q - q_d [rad]
``de``     error rate e1_dot = dq - dq_d [rad/s]
``qd``     reference q_d [rad]
``dqd``    reference rate [rad/s]
``ddqd``   reference acceleration [rad/s^2]
=========  ==========================================

The paper's choice (the default): Z = [q; dq; e1; e1_dot] (12 inputs for m = 3), N = 5 nodes, width
b = 5 ("b 2" in the extracted text read as b^2), centres ``c_j = (-1 + 0.5 (j - 1)) * ones`` (the paper
only says "according to the input range"; for N != 5 the default spreads the levels evenly over [-1, 1]).

Packed layout: ``[N, k, codes (k), widths (N), centres (N * k * m, node-major)]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._equality import ByValue, value_key
from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, check_keywords, frozen, positive, positive_int
from ..errors import ConfigError

INPUT_CODES = {"q": 0, "dq": 1, "e": 2, "de": 3, "qd": 4, "dqd": 5, "ddqd": 6}


@check_keywords
@dataclass(frozen=True, eq=False)
class RBFNetwork(ByValue):
    """RBF network structure (the weights are controller state, not part of this object).

    Args:
        centres: None for the default diagonal levels; a vector of N levels (node j's centre is
            ``level_j * ones``); or an (N, n_inputs) array of full centres (n_inputs = len(inputs) * m).
        width: b [same units as Z], > 0; a scalar or one per node.
        n_nodes: N (ignored when ``centres`` fixes it; a mismatch is an error).
        inputs: which signals make up Z, in order (codes in the module docstring).
    """

    centres: np.ndarray | None
    width: np.ndarray
    n_nodes: int
    inputs: tuple[str, ...]

    def __init__(self, centres: ArrayLike | None = None, width: ArrayLike = 5.0, n_nodes: int | None = None,
                 inputs: tuple[str, ...] | list[str] = ("q", "dq", "e", "de")) -> None:
        if isinstance(inputs, str):
            raise ConfigError(f"inputs must be a list of signal names, got the string {inputs!r}")
        ins = tuple(inputs)
        if not ins:
            raise ConfigError("inputs must name at least one signal")
        bad = [x for x in ins if x not in INPUT_CODES]
        if bad:
            raise ConfigError(f"unknown RBF input(s) {bad}; choose from {list(INPUT_CODES)}")
        if len(set(ins)) != len(ins):
            raise ConfigError(f"inputs must not repeat a signal, got {list(ins)}")
        if n_nodes is not None:
            positive_int("n_nodes", n_nodes)
        c: np.ndarray | None = None
        if centres is not None:
            try:
                c = np.asarray(centres, dtype=np.float64)
            except (TypeError, ValueError):
                raise ConfigError(f"centres must be numbers, got {centres!r}") from None
            if c.ndim not in (1, 2) or c.shape[0] < 1:
                raise ConfigError(f"centres must be a vector of N levels or an (N, n_inputs) array, "
                                  f"got shape {c.shape}")
            if not np.all(np.isfinite(c)):
                raise ConfigError("centres must be finite")
            if n_nodes is not None and c.shape[0] != n_nodes:
                raise ConfigError(f"centres has {c.shape[0]} rows but n_nodes = {n_nodes}")
            c = frozen(c)
        N = c.shape[0] if c is not None else (5 if n_nodes is None else int(n_nodes))
        w = positive("width", width)
        if w.shape[0] not in (1, N):
            raise ConfigError(f"width must be a scalar or one per node ({N}), got {w.shape[0]} entries")
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "width", w)
        object.__setattr__(self, "n_nodes", N)
        object.__setattr__(self, "inputs", ins)

    @classmethod
    @check_call_keywords
    def paper(cls) -> RBFNetwork:
        """Z = [q; dq; e1; e1_dot], 5 nodes, b = 5, centres -1, -0.5, 0, 0.5, 1 (times ones)."""
        return cls()

    def n_inputs(self, m: int) -> int:
        """Length of Z for a robot with m coordinates."""
        return len(self.inputs) * m

    def centre_matrix(self, m: int) -> np.ndarray:
        """The (N, n_inputs) centres for m coordinates [units of Z]."""
        k = self.n_inputs(m)
        if self.centres is None:
            return np.repeat(self.levels()[:, None], k, axis=1)
        if self.centres.ndim == 1:
            return np.repeat(np.asarray(self.centres)[:, None], k, axis=1)
        if self.centres.shape[1] != k:
            raise ConfigError(f"centres has {self.centres.shape[1]} columns; with inputs {list(self.inputs)} "
                              f"and {m} coordinates Z has {k} entries")
        return np.asarray(self.centres)

    def check_compatible(self, m: int) -> None:
        self.centre_matrix(m)

    def pack(self, m: int) -> np.ndarray:
        """Packed layout of the module docstring."""
        C = self.centre_matrix(m)
        w = np.broadcast_to(self.width, self.n_nodes)
        codes = [INPUT_CODES[x] for x in self.inputs]
        return np.concatenate([[float(self.n_nodes), float(len(codes))], codes, w, C.ravel()]).astype(np.float64)

    def packed_size(self, m: int) -> int:
        return 2 + len(self.inputs) + self.n_nodes + self.n_nodes * self.n_inputs(m)

    def features(self, Z: ArrayLike, m: int | None = None) -> np.ndarray:
        """S(Z) for one input vector (n_inputs,) or many (K, n_inputs); returns (N,) or (K, N)."""
        Za = np.asarray(Z, dtype=np.float64)
        mm = Za.shape[-1] // len(self.inputs) if m is None else m
        C = self.centre_matrix(mm)
        if Za.shape[-1] != C.shape[1]:
            raise ConfigError(f"Z has {Za.shape[-1]} entries, the network expects {C.shape[1]}")
        w = np.broadcast_to(self.width, self.n_nodes)
        d2 = np.sum((Za[..., None, :] - C) ** 2, axis=-1)
        return np.exp(-d2 / w**2)

    def levels(self) -> np.ndarray:
        """The default diagonal centre levels: -1 + 2 (j - 1)/(N - 1), i.e. -1, -0.5, 0, 0.5, 1 for N = 5."""
        N = self.n_nodes
        return np.zeros(1) if N == 1 else -1.0 + 2.0 * np.arange(N) / (N - 1)

    def _value_key(self) -> tuple[Any, ...]:
        """Equality by value (:class:`~spacerobot._equality.ByValue`): default centres count as their explicit
        levels, the same network (so a ``to_dict``/``from_dict`` round trip compares equal)."""
        return (type(self).__qualname__, value_key(self.levels() if self.centres is None else self.centres),
                value_key(self.width), self.n_nodes, tuple(self.inputs))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description; default centres are written as their explicit levels (same network)."""
        return {
            "centres": self.levels().tolist() if self.centres is None else self.centres.tolist(),
            "width": float(self.width[0]) if self.width.shape[0] == 1 else self.width.tolist(),
            "n_nodes": self.n_nodes,
            "inputs": list(self.inputs),
        }

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> RBFNetwork:
        unknown = set(d) - {"centres", "width", "n_nodes", "inputs"}
        if unknown:
            raise ConfigError(f"unknown RBFNetwork parameter(s) {sorted(unknown)}")
        return cls(**d)

    def __repr__(self) -> str:
        return "RBFNetwork(" + ", ".join(f"{k}={v}" for k, v in self.to_dict().items()) + ")"


@kernel(inline="always")
def rbf_features(p, o, q, dq, qd, dqd, ddqd, ws, o_z, o_s) -> None:
    """Assemble Z (into ``ws[o_z:]``) from the loop's signals and write S_j = exp(-|Z - c_j|^2 / b_j^2) into
    ``ws[o_s:o_s+N]``; the packed network starts at ``p[o]``. Offsets, not views, so no refcount traffic.
    """
    m = q.shape[0]
    N = int(p[o])
    k = int(p[o + 1])
    for a in range(k):
        code = int(p[o + 2 + a])
        for i in range(m):
            if code == 0:
                x = q[i]
            elif code == 1:
                x = dq[i]
            elif code == 2:
                x = q[i] - qd[i]
            elif code == 3:
                x = dq[i] - dqd[i]
            elif code == 4:
                x = qd[i]
            elif code == 5:
                x = dqd[i]
            else:
                x = ddqd[i]
            ws[o_z + a * m + i] = x
    nin = k * m
    w0 = o + 2 + k
    c0 = w0 + N
    for j in range(N):
        acc = 0.0
        for r in range(nin):
            d = ws[o_z + r] - p[c0 + j * nin + r]
            acc += d * d
        b = p[w0 + j]
        ws[o_s + j] = np.exp(-acc / (b * b))


@kernel
def _features_many(p, Q, dQ, Qd, dQd, ddQd, out) -> None:
    m = Q.shape[1]
    N = int(p[0])
    nin = int(p[1]) * m
    ws = np.empty(nin + N)
    for k in range(Q.shape[0]):
        rbf_features(p, 0, Q[k], dQ[k], Qd[k], dQd[k], ddQd[k], ws, 0, nin)
        for j in range(N):
            out[k, j] = ws[nin + j]


def features_along(net: RBFNetwork, q: np.ndarray, dq: np.ndarray, qd: np.ndarray, dqd: np.ndarray,
                   ddqd: np.ndarray) -> np.ndarray:
    """S(Z) along a record (arrays (K, m)) with the compiled kernel the laws use; returns (K, N)."""
    arrs = [np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64) for x in (q, dq, qd, dqd, ddqd)]
    out = np.empty((arrs[0].shape[0], net.n_nodes))
    _features_many(net.pack(arrs[0].shape[1]), *arrs, out)
    return out
