"""The immutable, validated description of a planar free-floating chain (Pinocchio-style model/data split).

Conventions (see docs/conventions.md):

* bodies 0..n, body 0 the spacecraft base, body i >= 1 link i; zero gravity, zero linear momentum, so the
  system's centre of mass (CoM) is fixed and is the origin of every position returned here;
* ``q = [base attitude, joint 1, ..., joint n]`` [rad], joint angles relative to the previous body;
  absolute angles ``phi_j = q_0 + ... + q_j``;
* generalised forces ``tau = [torque on the base, joint torques]`` [N m];
* ``lengths[i]`` [m] is body i's length; ``com_offsets[i]`` [m] is the distance of body i's CoM from its
  proximal end. For a link that is the joint it hangs from; for the base, the CoM lies
  ``a0 = lengths[0] - com_offsets[0]`` from joint 1 (with the paper's numbers, 0.5 m). The alternative reading
  of the paper (base CoM to joint 1 = l0 = 1 m) is ``com_offsets[0] = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .._jit import python_twin
from .._validate import (
    ArrayLike,
    check_call_keywords,
    check_keywords,
    did_you_mean,
    float_array,
    from_table,
    frozen,
    nonnegative,
    positive,
    vector,
)
from ..errors import ConfigError, UnknownKeywordError
from . import kernels


class BodyPositions(NamedTuple):
    """Positions relative to the fixed system CoM [m]; leading axes follow those of ``q``."""

    com: np.ndarray  #: (..., m, 2) each body's centre of mass
    joints: np.ndarray  #: (..., n, 2) joint i (between body i-1 and body i), i = 1..n
    end_effector: np.ndarray  #: (..., 2) distal end of the last link


@check_keywords
@dataclass(frozen=True, eq=False)
class Robot:
    """A planar free-floating chain: a base (body 0) and ``n >= 1`` links.

    Parameters (all base first, length ``n + 1``):
        masses: body masses [kg], > 0.
        inertias: moments of inertia about each body's CoM [kg m^2], > 0.
        lengths: body lengths [m], > 0.
        com_offsets: distance of each body's CoM from its proximal end [m], 0 <= d_i <= l_i.

    ``masses`` sets the number of bodies, so it must list every one; ``inertias``, ``lengths`` and
    ``com_offsets`` may each be one number for every body (``Robot(masses=[40, 4, 3], inertias=1.0, ...)``).

    The object is immutable; all derived quantities (barycentric vectors, packed kernel parameters) are
    computed once at construction.
    """

    masses: np.ndarray
    inertias: np.ndarray
    lengths: np.ndarray
    com_offsets: np.ndarray
    _N: np.ndarray = field(init=False, repr=False)
    _packed: np.ndarray = field(init=False, repr=False)

    def __init__(
        self, *, masses: ArrayLike, inertias: ArrayLike, lengths: ArrayLike, com_offsets: ArrayLike
    ) -> None:
        m_arr = positive("masses", masses)
        size = m_arr.shape[0]
        if size < 2:
            raise ConfigError(f"masses must list the base and at least one link (>= 2 entries), got {size}")
        J = positive("inertias", inertias, size)
        L = positive("lengths", lengths, size)
        d = nonnegative("com_offsets", com_offsets, size)
        bad = np.nonzero(d > L)[0]
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"com_offsets[{i}] = {d[i]} exceeds lengths[{i}] = {L[i]}: a CoM offset must lie on its body "
                "(0 <= com_offsets[i] <= lengths[i])"
            )
        object.__setattr__(self, "masses", m_arr)
        object.__setattr__(self, "inertias", J)
        object.__setattr__(self, "lengths", L)
        object.__setattr__(self, "com_offsets", d)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, in the user's terms
            N = _barycentric(m_arr, L, d)
            P = (N * m_arr[:, None]).T @ N
        if not (np.all(np.isfinite(N)) and np.all(np.isfinite(P))):
            raise ConfigError(f"the robot's mass-matrix constants overflow float64 (masses up to {m_arr.max():g} kg, "
                              f"lengths up to {L.max():g} m): give the masses, inertias and lengths in units that "
                              "keep m l^2 below about 1e300")
        object.__setattr__(self, "_N", frozen(N))
        object.__setattr__(self, "_packed", frozen(np.concatenate([[float(size)], P.ravel(), J])))

    # -- construction -----------------------------------------------------------------------------------
    @classmethod
    @check_call_keywords
    def paper(cls, *, base_com_to_joint1: str = "l0-d0") -> Robot:
        """The robot of the paper's section 4 (m = 40, 4, 3 kg; J = 16.67, 1.5, 1.5 kg m^2; l = d/0.5 = 1 m).

        ``base_com_to_joint1="l0-d0"`` (default) puts the base CoM 0.5 m from joint 1; ``"l0"`` is the
        alternative reading of the paper (1 m), run as a sensitivity check.
        """
        if base_com_to_joint1 not in ("l0-d0", "l0"):
            raise ConfigError(f"base_com_to_joint1 must be 'l0-d0' or 'l0', got {base_com_to_joint1!r}")
        d0 = 0.5 if base_com_to_joint1 == "l0-d0" else 0.0
        return cls(
            masses=[40.0, 4.0, 3.0],
            inertias=[16.67, 1.5, 1.5],
            lengths=[1.0, 1.0, 1.0],
            com_offsets=[d0, 0.5, 0.5],
        )

    def replace(self, **changes: ArrayLike) -> Robot:
        """A copy with some parameters changed (validated again); unknown names raise ``ConfigError``."""
        params = self.to_dict()
        unknown = sorted(set(changes) - set(params))
        if unknown:
            raise UnknownKeywordError(f"unknown Robot parameter(s) {unknown}{did_you_mean(unknown, list(params))}; "
                                      f"expected {sorted(params)}")
        params.update(changes)
        return Robot(**params)

    @check_call_keywords
    def to_dict(self) -> dict[str, list[float]]:
        """The constructor's arguments as plain lists (round-trips through ``Robot(**d)``)."""
        return {
            "masses": self.masses.tolist(),
            "inertias": self.inertias.tolist(),
            "lengths": self.lengths.tolist(),
            "com_offsets": self.com_offsets.tolist(),
        }

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Robot:
        """The inverse of :meth:`to_dict` (a one-line ConfigError for a missing or unknown key)."""
        return from_table(cls, d)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Robot):
            return NotImplemented
        return all(np.array_equal(a, b) for a, b in zip(self._fields(), other._fields(), strict=True))

    def __hash__(self) -> int:
        return hash(tuple(tuple(a.tolist()) for a in self._fields()))

    def _fields(self) -> tuple[np.ndarray, ...]:
        return (self.masses, self.inertias, self.lengths, self.com_offsets)

    def __repr__(self) -> str:
        d = self.to_dict()
        return "Robot(" + ", ".join(f"{k}={v}" for k, v in d.items()) + ")"

    # -- sizes and derived constants --------------------------------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links (joints) n."""
        return self.masses.shape[0] - 1

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates n + 1 (base attitude + joints)."""
        return self.masses.shape[0]

    @property
    def total_mass(self) -> float:
        """Total mass M [kg]."""
        return float(self.masses.sum())

    @property
    def barycentric(self) -> np.ndarray:
        """Barycentric matrix N [m]: body i's CoM is ``r_i = sum_j N_ij e_j``, ``e_j = (cos phi_j, sin phi_j)``."""
        return self._N

    @property
    def packed(self) -> np.ndarray:
        """Read-only float64 array consumed by the compiled kernels: ``[m, P (m*m), J (m)]``."""
        return self._packed

    @check_call_keywords
    def energy_coefficients(self) -> np.ndarray:
        """E1..E6 of the paper's Appendix A (n = 2 only) [kg m^2], with the corrected E1..E3 parentheses."""
        if self.n_links != 2:
            raise ConfigError(f"energy_coefficients() is defined for n = 2 links, this robot has {self.n_links}")
        N, m, J = self._N, self.masses, self.inertias
        E = np.empty(6)
        for k in range(3):
            E[k] = 0.5 * (J[k] + np.sum(m * N[:, k] ** 2))
        E[3] = np.sum(m * N[:, 0] * N[:, 1])
        E[4] = np.sum(m * N[:, 0] * N[:, 2])
        E[5] = np.sum(m * N[:, 1] * N[:, 2])
        return E

    # -- dynamics (thin wrappers over the compiled kernels) --------------------------------------------
    def _state(self, name: str, x: ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(vector(name, x, self.n_dof, broadcast=False))

    @check_call_keywords
    def mass_matrix(self, q: ArrayLike, *, compiled: bool = True) -> np.ndarray:
        """D(q) [kg m^2], symmetric positive definite, (n+1) x (n+1).

        ``compiled=False`` evaluates the same kernel's interpreted twin (:func:`spacerobot._jit.python_twin`: the
        same source run by Python, about 0.1 ms): nothing is compiled, which on an empty Numba cache saves the
        kernel's 0.7 s compile for a one-off evaluation (the baseline presets' gains use it), with the same
        numbers up to libm's rounding of cos (bit for bit at q = 0; tests/test_gains_twin.py).
        """
        D = np.empty((self.n_dof, self.n_dof))
        fn = kernels.mass_matrix_into if compiled else python_twin(kernels.mass_matrix_into)
        fn(self._packed, self._state("q", q), D)
        return D

    @check_call_keywords
    def coriolis_matrix(self, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
        """Christoffel C(q, dq) [kg m^2/s]; ``Ddot - 2C`` is skew-symmetric."""
        C = np.empty((self.n_dof, self.n_dof))
        kernels.coriolis_matrix_into(self._packed, self._state("q", q), self._state("dq", dq), C)
        return C

    @check_call_keywords
    def forward_dynamics(self, q: ArrayLike, dq: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """ddq [rad/s^2] solving ``D(q) ddq + C(q, dq) dq = tau`` (tau [N m], base torque first)."""
        ddq = np.empty(self.n_dof)
        work = np.empty((self.n_dof, self.n_dof))
        ok = kernels.forward_dynamics_into(
            self._packed, self._state("q", q), self._state("dq", dq), self._state("tau", tau), ddq, work
        )
        if not ok:  # pragma: no cover - D is positive definite for every valid Robot
            raise ConfigError("mass matrix is not positive definite at this configuration")
        return ddq

    @check_call_keywords
    def kinetic_energy(self, q: ArrayLike, dq: ArrayLike) -> float:
        """T = 1/2 dq' D(q) dq [J]."""
        work = np.empty((self.n_dof, self.n_dof))
        return float(kernels.kinetic_energy(self._packed, self._state("q", q), self._state("dq", dq), work))

    @check_call_keywords
    def angular_momentum(self, q: ArrayLike, dq: ArrayLike) -> float:
        """Total angular momentum about the system CoM [kg m^2/s]; equals ``(D dq)_0`` since q_0 is cyclic."""
        return float((self.mass_matrix(q) @ self._state("dq", dq))[0])

    @check_call_keywords
    def body_positions(self, q: ArrayLike) -> BodyPositions:
        """Each body's CoM, each joint and the end effector relative to the fixed system CoM [m].

        ``q`` may be one configuration (n+1,) or a trajectory (..., n+1); outputs gain the same leading axes.
        """
        qa = float_array("q", q)
        if qa.shape[-1:] != (self.n_dof,):
            raise ConfigError(f"q must have {self.n_dof} entries in its last axis, got shape {qa.shape}")
        if not np.all(np.isfinite(qa)):
            raise ConfigError("q must be finite")
        phi = np.cumsum(qa, axis=-1)
        e = np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (..., m, 2)
        com = np.einsum("ij,...jk->...ik", self._N, e)
        a0 = self.lengths[0] - self.com_offsets[0]
        joints = [com[..., 0, :] + a0 * e[..., 0, :]]
        for i in range(1, self.n_links):
            joints.append(joints[-1] + self.lengths[i] * e[..., i, :])
        end = joints[-1] + self.lengths[-1] * e[..., -1, :]
        return BodyPositions(com=com, joints=np.stack(joints, axis=-2), end_effector=end)


def _barycentric(m: np.ndarray, L: np.ndarray, d: np.ndarray) -> np.ndarray:
    """N_ij such that r_i = sum_j N_ij e_j with sum_i m_i r_i = 0 (system CoM at the origin)."""
    size = m.shape[0]
    rel = np.zeros((size, size))  # body i's CoM relative to the base CoM, in the e_j basis
    for i in range(1, size):
        rel[i, 0] = L[0] - d[0]
        rel[i, 1:i] = L[1:i]
        rel[i, i] = d[i]
    return rel - (m @ rel) / m.sum()
