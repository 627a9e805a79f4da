"""Adaptive step control against a torque that jumps: the one check simulate(), scenario notes, campaigns and
gain tuning share.

Dormand-Prince's error control assumes a smooth right-hand side. A law whose applied torque jumps as the state
varies (``Controller.discontinuity``: SMC's sign switching, an MBFT dead-zone inverse that over-compensates the
plant's dead zone) puts a jump inside every step that crosses it, so the controller rejects and halves the step
until the jump fits in a step of rounding size, and the closed loop then chatters across the switching surface
with such steps. Measured: SMC with sign switching, 1 s simulated, 715,490 steps of which 261,437 rejected
(docs/campaigns.md). At a fixed step (rk4, which a sampled law, ``sample_period``, needs anyway) the same law
costs what any law costs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..actuators import Actuator
    from ..control.base import Controller

__all__ = ["chatter_reason"]


def chatter_reason(controller: Controller, actuator: Actuator, method: str) -> str | None:
    """Why dopri5 would chatter on this closed loop, as a sentence ending in what to do instead; None if it would
    not (another method, or a law without a jump)."""
    if method != "dopri5":
        return None
    reason = controller.discontinuity(actuator)
    if not reason:
        return None
    return (f"{reason}: dopri5's step control shrinks its step at every jump and the run crawls (SMC with sign "
            "switching: 715,490 steps for 1 s); use method = \"rk4\" at a fixed dt")
