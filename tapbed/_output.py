"""The output folder of a command, checked before the command does any work."""

import errno
import os
import tempfile
from pathlib import Path

from acquisition import InputError

__all__ = ["check_output_file", "check_output_folder"]


def check_output_folder(path, flag="-o"):
    """Refuse, in one line, an output path that cannot be a folder to write into.

    Called first by every command, so a run is not lost to a bad ``-o`` after
    its work is done. It leaves nothing behind: a folder that does not exist
    yet is made to see that it can be, then removed again.

    Parameters
    ----------
    path : str or path-like
        The output folder asked for.
    flag : str
        The option it came from, named in the error.

    Raises
    ------
    acquisition.InputError
        The path is an existing file, lies under a file, or is somewhere the
        system refuses a folder (no permission, a read-only or virtual file
        system such as /sys, a name too long).
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise InputError(path, flag, "is a file; expected a folder to write into (or a "
                                         "path where one can be made)")
        existing = next(p for p in (path, *path.parents) if p.exists() or p == Path(p.anchor))
        if not existing.is_dir():
            raise InputError(path, flag, f"lies under the file {existing}; expected a folder "
                                         "to write into")
        if existing == path:
            fd, probe = tempfile.mkstemp(dir=path, prefix=".tapbed-probe-")
            os.close(fd)
            os.unlink(probe)
        else:
            made = existing / path.relative_to(existing).parts[0]
            made.mkdir()
            made.rmdir()
    except OSError as err:
        raise _refused(path, flag, err, "a folder this user may write into") from None


def check_output_file(path, flag="-o"):
    """Refuse, in one line, an output path that cannot be a file to write.

    The file's folder must exist and take a new file (a temporary one is
    made there and removed again); the path itself must not be a folder. An
    existing file is fine: it is replaced, atomically, once the work is done.

    Parameters
    ----------
    path : str or path-like
        The output file asked for.
    flag : str
        The option it came from, named in the error.

    Raises
    ------
    acquisition.InputError
        The path is a folder, its folder is missing or a file, or the system
        refuses a file there.
    """
    path = Path(path)
    parent = path.parent
    try:
        if path.is_dir():
            raise InputError(path, flag, "is a folder; expected a file to write")
        existing = next(p for p in (parent, *parent.parents) if p.exists() or p == Path(p.anchor))
        if not existing.is_dir():
            raise InputError(path, flag, f"lies under the file {existing}; expected a file in "
                                         "an existing folder")
        if existing != parent:
            raise InputError(path, flag, f"its folder {parent} does not exist; expected a "
                                         "file in an existing folder")
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".tapbed-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise _refused(path, flag, err, "a file this user may write") from None


def _refused(path, flag, err, expected):
    # The system's refusal of a probe, as the one line the commands print.
    reason = err.strerror or errno.errorcode.get(err.errno, str(err))
    return InputError(path, flag, f"cannot be written here ({reason}); expected {expected}")
