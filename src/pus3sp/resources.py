"""Memory the machine can give a run, checked before a large allocation instead of failing inside it."""

from __future__ import annotations

import os

from pus3sp.errors import InputError

#: Fraction of the available memory one run may plan to use.
MEMORY_FRACTION = 0.5


def available_memory_bytes() -> int:
    """Memory available to new allocations [bytes]: MemAvailable of /proc/meminfo, else the physical size."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 << 30


def require_memory(n_items: float, bytes_each: float, what: str, remedy: str) -> None:
    """Refuse (InputError, exit 2) a run whose estimated memory exceeds MEMORY_FRACTION of what is available.

    Args:
        n_items: how many samples, steps or frames the run holds at once.
        bytes_each: the measured memory per item [bytes] (an upper estimate).
        what: the run, for the message (e.g. "the reference engine over 4e9 samples").
        remedy: what to do instead (e.g. "use --engine fast --stream, or a larger --dt").
    """
    need = float(n_items) * float(bytes_each)
    budget = MEMORY_FRACTION * available_memory_bytes()
    if need > budget:
        raise InputError(
            f"{what} would need about {_size(need)} of memory, more than this machine can give "
            f"({_size(budget)}, half of what is available): {remedy}"
        )


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} EB"  # pragma: no cover
