"""The memory limit of work that is refused before anything is allocated.

The limit is :data:`DEFAULT_MEMORY_FRACTION` of the memory of this computer (or of its
container, where a cgroup sets less), or a size given (``--max-memory`` on the command line,
``max_memory_bytes`` in the Python API). The command line (``railspectrum.cli.common``) and
:func:`railspectrum.sweep.run_sweep` (the table of every configuration it keeps) share it.

A computing module: it imports nothing of railspectrum's, so that the computing modules can
use it. :func:`format_bytes` is the twin of ``railspectrum.io.files.format_bytes``, which
``io`` keeps for its own messages because ``io`` imports nothing of railspectrum's either; a
test holds the two to the same text.
"""

from __future__ import annotations

import contextlib
import math
import os

__all__ = ["DEFAULT_MEMORY_FRACTION", "format_bytes", "memory_limit", "physical_memory_bytes"]

#: The share of the computer's memory work may plan to use, unless a limit is given.
DEFAULT_MEMORY_FRACTION = 0.5


def format_bytes(n: float) -> str:
    """A size in bytes in words: ``512 B``, ``3.1 MiB``, ``12 GiB``; beyond ``1024 EiB`` in
    powers of ten (``4.2e+24 B``). Any int or float, however large."""
    size = float(n) if n < 1e300 else math.inf
    if size < 1024:
        return f"{size:.0f} B"
    for unit in ("KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        size /= 1024.0
        if size < 1024:
            return f"{size:.1f} {unit}" if size < 100 else f"{size:.0f} {unit}"
    return f"{float(n):.2g} B" if n < 1e300 else f"10^{len(str(int(n))) - 1} B"


def physical_memory_bytes() -> int | None:
    """The memory of this computer, bytes (``os.sysconf``), or less if a container (cgroup)
    limits this process to less; ``None`` where it cannot be known."""
    total: int | None = None
    with contextlib.suppress(ValueError, OSError, AttributeError):
        total = int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    for limit_file in ("/sys/fs/cgroup/memory.max",
                       "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        with contextlib.suppress(OSError, ValueError):
            with open(limit_file, encoding="ascii") as f:
                limit = int(f.read().strip())
            if 0 < limit < (total or 2**62):
                total = limit
            break
    return total if total and total > 0 else None


def memory_limit(max_memory: int | None, option: str = "--max-memory"
                 ) -> tuple[int | None, str]:
    """The memory limit, bytes (``None``: unknown, no limit), and how to say it.

    Parameters
    ----------
    max_memory
        The limit given, bytes, or ``None`` for the default: :data:`DEFAULT_MEMORY_FRACTION`
        of :func:`physical_memory_bytes`.
    option
        How the limit is given, for the text (``--max-memory``, ``max_memory_bytes``).
    """
    if max_memory is not None:
        return max_memory, f"the limit of {format_bytes(max_memory)} ({option})"
    total = physical_memory_bytes()
    if total is None:
        return None, "no limit"
    limit = int(total * DEFAULT_MEMORY_FRACTION)
    return limit, (f"the limit of {format_bytes(limit)} (half of the {format_bytes(total)} "
                   f"this computer has; {option} changes it)")
