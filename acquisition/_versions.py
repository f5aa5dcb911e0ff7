"""The versions a result was made with, for the JSON sidecars (run.json, process.json, ...).

The package's version comes from its installed metadata, so no package has to
import `tapbed` (the command line above them all) to learn it.
"""

import hashlib
import importlib
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["package_version", "source_digest", "versions"]

# A module's key in the versions dict where its import name is not the one users know.
_KEYS = {"cv2": "opencv"}


def package_version():
    """The installed version of tapbed, or ``"0.0.0+unknown"`` in an uninstalled source tree."""
    try:
        return version("tapbed")
    except PackageNotFoundError:
        return "0.0.0+unknown"


def versions(*modules):
    """tapbed's and Python's versions and those of ``modules``.

    Parameters
    ----------
    *modules : str
        Import names (``"numpy"``, ``"cv2"``); each is imported if it is not yet.

    Returns
    -------
    dict
        ``{"tapbed": ..., "python": ..., "numpy": ..., "opencv": ...}``.
    """
    out = {"tapbed": package_version(), "python": platform.python_version()}
    for name in modules:
        out[_KEYS.get(name, name)] = importlib.import_module(name).__version__
    return out


def source_digest(paths):
    """A short digest of the source files a cached result was made by.

    The version number does not change while tapbed is worked on (an editable
    install); the source does. A result kept beside this digest is valid only
    while the digest of the same files still matches.

    Parameters
    ----------
    paths : iterable of path-like
        The source files, in any order.

    Returns
    -------
    str
        16 hex digits of the SHA-256 over each file's name and bytes.
    """
    digest = hashlib.sha256()
    for path in sorted(Path(p) for p in paths):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]
