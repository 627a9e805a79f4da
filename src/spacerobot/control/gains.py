"""Every gain choice of the project in one place: the paper's printed gains and our baseline designs.

The paper prints the funnel, K1..K4, Gamma and sigma for MBFT/NNFT (section 4) but gives no design for PD,
SMC or PNN, no regularisation constant c and no ideal-weight data. Our choices (spec section 7,
docs/derivation.md section 8) scale every baseline gain with the diagonal of the nominal inertia matrix at
q = 0, so each joint gets the same closed-loop bandwidth whatever its inertia:

* PD: ``Kp = wn^2 diag D^(0)``, ``Kd = 2 zeta wn diag D^(0)`` with wn = 5 rad/s, zeta = 1 (critically damped,
  a 5 rad/s loop is 5x faster than the 1 rad/s reference);
* SMC: ``s = e1_dot + Lam e1`` with Lam = 5 1/s (the same 5 rad/s), ``Ks = Lam diag D^(0)`` (so the
  linear part ``Ks s ~ Lam^2 D e1`` equals the PD's stiffness), switching gain ``k_sw = 10 N m`` = twice the
  dead-zone breakpoint (|Delta_u| <= 5 N m), boundary layer 0.05 rad/s when a smooth switch is chosen;
* PNN: ``Kd = 5 diag D^(0)`` (same bandwidth as SMC's Ks), H-infinity damping ``1/(2 gamma^2)`` with
  gamma = 1, Lam = 5, gradient gain Gamma = 10.

Each number below is used by a preset (``MBFT.paper``, ``NNFT.paper``, ``NNFT.strong``, ``PD.default``,
``SMC.default``, ``PNN.default``); change it here.

**Presets for robots with other than three coordinates** (:func:`sized_to`). The paper prints K3, K4 with three
entries, one per coordinate of its robot (base, joint 1, joint 2). For m = 3 coordinates they are used exactly as
printed, whatever the robot (so every m = 3 preset is unchanged). For any other m they are transferred by
inertia, as the baselines are designed: each coordinate keeps the ratio ``K / diag D(0)`` that the printed gain
has on the paper robot's coordinate of the same *role* (:func:`by_role`: the base's for the base, the paper's
last joint's for the last joint, the paper's first joint's for every joint in between; a 1-link arm gets the
base and last-joint ratios), times the robot's own ``diag D(0)``: each coordinate keeps the paper's rate K/D, as
PD.default keeps one bandwidth. Diagonal scaling cannot keep the *coupled* rates of a long chain: on the 6-link
arm of tests/test_general_n.py, max eig(D(0)^-1 K4) is 251 1/s for NNFT.strong (51 on the paper's robot), and
RK4 needs dt <= 0.5 ms there (dopri5 adapts). On a light link the strong K3 also falls below the 5 N m dead
zone. The scalar gains (K1, K2, Gamma, sigma) and the funnel broadcast to any m. docs/derivation.md section 11
compares this with keeping the printed torques.
"""

from __future__ import annotations

import numpy as np

from .._validate import positive_scalar
from ..model import Robot

# -- the paper (section 4) ---------------------------------------------------------------------------------
PAPER_K1 = 2.5  #: virtual-control unit-vector gain [rad/s]
PAPER_K2 = 0.1  #: virtual-control cubic gain [1/(rad^2 s)]
PAPER_K3 = (0.5, 1.0, 0.5)  #: torque unit-vector gain [N m]
PAPER_K4 = (6.0, 2.0, 2.0)  #: torque cubic gain [N m s^3/rad^3]
PAPER_GAMMA = 1.0  #: NN update gain Gamma_i [-]
PAPER_SIGMA_W = 0.5  #: NN sigma-leakage [-]
#: regularisation of every unit vector x/sqrt(x.x + c) (the paper leaves c open; spec section 8)
DEFAULT_C = 1e-4

# -- NNFT "strong": the printed K3, K4 scaled by 20 (spec section 6) -------------------------------------------
#: K3 above the 5 N m dead zone, K4 scaled toward the inertia; tested to keep the error inside the funnel
STRONG_K3 = (10.0, 20.0, 10.0)
STRONG_K4 = (120.0, 40.0, 40.0)

# -- baselines (ours; spec section 7) ---------------------------------------------------------------------------
PD_WN = 5.0  #: PD natural frequency [rad/s]
PD_ZETA = 1.0  #: PD damping ratio [-]
SMC_LAMBDA = 5.0  #: sliding-surface slope [1/s]
SMC_K_SWITCH = 10.0  #: switching gain [N m], 2x the dead-zone breakpoint
SMC_BOUNDARY = 0.05  #: boundary-layer width for the smooth switches [rad/s]
PNN_LAMBDA = 5.0  #: sliding-surface slope [1/s]
PNN_KD_FACTOR = 5.0  #: Kd = factor * diag D^(0) [1/s]
PNN_GAMMA_H = 1.0  #: H-infinity attenuation level gamma; adds 1/(2 gamma^2) damping [-]
PNN_GAMMA = 10.0  #: gradient update gain Gamma [-]


def inertia_diagonal(robot: Robot) -> np.ndarray:
    """diag D(0) [kg m^2]: the scale of every baseline gain (33.54, 9.85, 2.20 for the paper's robot).

    Evaluated by the mass-matrix kernel's interpreted twin (``Robot.mass_matrix(q, compiled=False)``), equal bit
    for bit to the compiled kernel (tests/test_gains_twin.py). A preset such as ``PD.default(robot)`` therefore
    compiles nothing: on an empty Numba cache the kernel's compile (about 0.7 s) would otherwise run alone,
    before the first ``simulate()`` shares its compile work with a helper process (spacerobot/_compile_ahead.py).
    """
    return np.diag(robot.mass_matrix(np.zeros(robot.n_dof), compiled=False)).copy()


def pd_gains(robot: Robot, wn: float = PD_WN, zeta: float = PD_ZETA) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Kd) = (wn^2 diag D(0), 2 zeta wn diag D(0)) [N m/rad, N m s/rad]; wn [rad/s] and zeta [-] must be
    numbers > 0 (a one-line ConfigError naming them otherwise)."""
    wn = positive_scalar("wn", wn)
    zeta = positive_scalar("zeta", zeta)
    d = inertia_diagonal(robot)
    return wn * wn * d, 2.0 * zeta * wn * d


def smc_ks(robot: Robot, lam: float | np.ndarray = SMC_LAMBDA) -> np.ndarray:
    """SMC linear gain Ks = Lam diag D(0) [N m s/rad]."""
    return np.asarray(lam, dtype=np.float64) * inertia_diagonal(robot)


def pnn_kd(robot: Robot, factor: float = PNN_KD_FACTOR) -> np.ndarray:
    """PNN damping Kd = factor diag D(0) [N m s/rad]."""
    return factor * inertia_diagonal(robot)


def by_role(values: tuple[float, ...] | np.ndarray, m: int) -> np.ndarray:
    """Per-coordinate (base, joint 1, joint 2) values of the paper's robot assigned to m >= 2 coordinates by
    role (module docstring): unchanged for m = 3, else ``[base, joint1 x (m - 2), joint2]`` (m = 2: base, joint2)."""
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"by_role assigns the paper's three per-coordinate values, got shape {v.shape}")
    if m == 3:
        return v.copy()
    if m < 2:
        raise ValueError(f"a robot has at least 2 coordinates (base and one joint), got {m}")
    return np.concatenate([v[:1], np.full(m - 2, v[1]), v[2:]])


def sized_to(values: tuple[float, ...] | np.ndarray, robot: Robot) -> np.ndarray:
    """The paper's three-entry gain (K3 or K4) for ``robot`` (module docstring): as printed for 3 coordinates,
    else ``by_role(values / diag D_paper(0)) * diag D(0)`` [units of the gain]."""
    if robot.n_dof == 3:
        return np.asarray(values, dtype=np.float64).copy()
    ratio = np.asarray(values, dtype=np.float64) / inertia_diagonal(Robot.paper())
    return by_role(ratio, robot.n_dof) * inertia_diagonal(robot)
