"""The controller interface (pyro-style dynamic controllers: internal state, its derivative, an output).

A controller configuration is immutable and validated. It declares up front

* the size and initial value of its internal state ``z`` (e.g. NN weights), integrated by the simulator
  together with the plant, never updated inside a right-hand side;
* how its gains pack into one float64 array for its compiled law.

Its law is a compiled function with the fixed signature::

    law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> status

that writes the command ``v`` [N m] and the state derivative ``dz`` and returns 0, or
:data:`~spacerobot.control.kinds.OUTSIDE_FUNNEL` when a barrier is evaluated outside its feasible set.
``ws`` is float64 scratch. The simulator's driver dispatches on :attr:`Controller.kind`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Self

import numpy as np

from ..errors import ConfigError


class Controller:
    """Base of every controller configuration."""

    kind: ClassVar[int]
    label: ClassVar[str]

    def state_size(self, m: int) -> int:
        """Length of the internal state for a robot with m generalised coordinates."""
        return 0

    def initial_state(self, m: int) -> np.ndarray:
        """Initial internal state z(0) (zeros unless overridden)."""
        return np.zeros(self.state_size(m))

    def state_labels(self, m: int) -> list[str]:
        """Names of the internal-state entries (for tables)."""
        return [f"z{i}" for i in range(self.state_size(m))]

    def pack(self, m: int) -> np.ndarray:  # pragma: no cover - abstract
        """Gains packed into one float64 array for the compiled law."""
        raise NotImplementedError

    def check_compatible(self, m: int) -> None:
        """Raise ConfigError if this controller cannot drive a robot with m coordinates."""

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def replace(self, **changes: Any) -> Self:
        """A copy with some parameters changed (validated again); an unknown name raises ConfigError.

        Every controller is a frozen dataclass whose fields are exactly its constructor's parameters.
        """
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = set(changes) - set(kw)
        if unknown:
            raise ConfigError(f"unknown {type(self).__name__} parameter(s) {sorted(unknown)}; "
                              f"expected some of {sorted(kw)}")
        kw.update(changes)
        return type(self)(**kw)


class NetworkWeights:
    """Mixin for controllers whose internal state is the weight matrix W (n_nodes x m) of ``self.network``."""

    network: Any

    def state_size(self, m: int) -> int:
        return self.network.n_nodes * m

    def state_labels(self, m: int) -> list[str]:
        return [f"W[{j},{i}]" for j in range(self.network.n_nodes) for i in range(m)]

    def weights(self, z: np.ndarray, m: int) -> np.ndarray:
        """The weight matrices W (..., N, m) from controller states z (..., N m)."""
        za = np.asarray(z)
        return za.reshape(*za.shape[:-1], self.network.n_nodes, m)


def per_joint(name: str, a: np.ndarray, m: int) -> np.ndarray:
    """Broadcast a length-1 gain to m joints, or check its length is m."""
    if a.shape[0] == 1:
        return np.full(m, a[0])
    if a.shape[0] != m:
        raise ConfigError(f"{name} has {a.shape[0]} entries, the robot has {m} coordinates")
    return np.asarray(a, dtype=np.float64)
