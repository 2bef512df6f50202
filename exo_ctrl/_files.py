"""The one check every file reader makes first: an existing regular file of bounded size.

A FIFO or a device would block a reader or never end, a folder is no file, and an
oversized file is refused before it is read. URDF, recording and estimator-file readers
call :func:`regular_file_size` with their own exception type, so each reports in its own
terms (``URDFError``, ``DataFormatError``, ``ParameterFileError``).
"""

from __future__ import annotations

import stat
from collections.abc import Callable
from pathlib import Path


def regular_file_size(path: Path, limit: int, what: str,
                      error: Callable[[str], Exception]) -> int:
    """Size [bytes] of ``path`` when it is a regular file of at most ``limit`` bytes.

    Args:
        path: The file.
        limit: Largest accepted size [bytes].
        what: What the file should be, for the messages ("URDF", "recording", ...).
        error: Builds the exception to raise from a message (it names the file).

    Raises:
        Exception: ``error(message)`` when the file is missing, unreadable, not a regular
            file (a folder, FIFO or device) or larger than ``limit``.
    """
    try:
        st = path.stat()
    except FileNotFoundError as err:
        raise error(f"{what} file not found: {path} (cannot read it)") from err
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err}") from err
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path} is not a regular file (a folder, FIFO or device); expected a "
                    f"{what} file")
    if st.st_size > limit:
        raise error(f"{path} has {st.st_size} bytes; a {what} file has at most {limit}")
    return int(st.st_size)
