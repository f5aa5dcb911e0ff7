"""Memory a command may use, checked before it starts work it could not finish."""

import os

from acquisition import InputError

__all__ = ["available_memory", "refuse_beyond_memory"]


def available_memory():
    """Bytes of memory this process could still get: MemAvailable, else all of it."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def refuse_beyond_memory(memory, where, field, what, fits):
    """Raise `InputError` when ``memory`` bytes exceed what is available.

    Parameters
    ----------
    memory : float
        Bytes the work needs at once.
    where, field : str or None
        The file or flag, and the field, that set its size (named in the error).
    what : str
        What needs the memory, e.g. ``"20000 disks"``.
    fits : callable
        ``fits(available)`` says, in words, how much would fit, e.g.
        ``"at most about 9000 disks"``.
    """
    available = available_memory()
    if memory > available:
        raise InputError(where, field, f"{what} need about {memory / 1e9:.3g} GB of memory, "
                                       f"more than the {available / 1e9:.3g} GB available "
                                       f"here; expected {fits(available)}")
