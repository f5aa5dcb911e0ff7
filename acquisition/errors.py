"""The one error type every stage raises for bad user input.

The CLI turns it into a single line on stderr and exit status 2, so its message
must name where the problem is (file), what is wrong (field) and what was
expected.
"""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: a file, a field in it, and what was expected.

    Parameters
    ----------
    source : str or path-like or None
        The file (or command-line option) the bad value came from.
    field : str or None
        The field, column or option that is wrong, e.g. ``"pulse.nu_hz"``.
    expected : str
        What was expected, in words a user can act on, e.g.
        ``"a frequency > 0 Hz, got -3"``.
    """

    def __init__(self, source, field, expected):
        self.source = None if source is None else str(source)
        self.field = field
        self.expected = expected
        where = ": ".join(p for p in (self.source, field) if p)
        super().__init__(f"{where}: {expected}" if where else expected)
