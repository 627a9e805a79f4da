"""The memory this machine can give a job, and a one-line refusal of a job that would need more.

A run records its whole trajectory and a campaign holds its whole table in this process; both sizes are known
before any work starts, so a job that cannot fit says so at once instead of failing with a bare MemoryError
(or being killed by the system) after minutes. Only Linux tells the available memory (``MemAvailable`` of
/proc/meminfo: free memory plus what the kernel can reclaim); elsewhere nothing is checked.
"""

from __future__ import annotations

from pathlib import Path

from .errors import ConfigError

#: needs below this many bytes are not checked (no machine that runs the package lacks them)
SMALL = 64 * 2**20


def available_bytes() -> int | None:
    """The memory available to a new allocation [bytes] (Linux ``MemAvailable``), or None when unknown."""
    try:
        for line in Path("/proc/meminfo").read_text(encoding="ascii").splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def gib(n: float) -> str:
    """``n`` bytes as GiB with 3 significant digits."""
    return f"{n / 2**30:.3g} GiB"


def require(need: float, what: str, advice: str) -> None:
    """A one-line ConfigError if ``need`` bytes exceed the available memory: ``<what> would need about X of memory,
    more than the Y available; <advice>``."""
    if need < SMALL:  # every run of a normal size: no file read on the way
        return
    avail = available_bytes()
    if avail is not None and need > avail:
        raise ConfigError(f"{what} would need about {gib(need)} of memory, more than the {gib(avail)} available "
                          f"on this machine; {advice}")
