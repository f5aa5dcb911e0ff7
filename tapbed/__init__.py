"""tapbed: the command line and the workflows that compose several stages.

The four stages are top-level packages of their own (`acquisition`,
`imaging`, `sim`, `compare`); this package only glues them: the ``tapbed``
command, the demo and the virtual experiment (simulation -> photos).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tapbed")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
