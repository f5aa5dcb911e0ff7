"""The one error type every stage raises for bad user input.

The CLI turns it into a single line on stderr and exit status 2, so its message
must name where the problem is (file), what is wrong (field) and what was
expected. When one file has several problems (a ``run.toml`` with two bad
fields), each further problem follows on a line of its own, again naming the
file and the field, so the user can fix them all in one go.
"""

__all__ = ["InputError"]


def _line(source, field, expected):
    where = ": ".join(p for p in (source, field) if p)
    return f"{where}: {expected}" if where else expected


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
    more : sequence of (field, expected), optional
        Further problems in the same source, one message line each.

    Attributes
    ----------
    problems : list of (field, expected)
        Every problem, the first one included.
    """

    def __init__(self, source, field, expected, more=()):
        self.source = None if source is None else str(source)
        self.field = field
        self.expected = expected
        self.problems = [(field, expected), *more]
        super().__init__("\n".join(_line(self.source, f, e) for f, e in self.problems))
