# SPDX-License-Identifier: Apache-2.0
"""What the command-line tools share: when the file system refuses (an ``--out`` folder that cannot
be made, a file that cannot be written, a full disk), the command ends with one line naming the
path and the reason, exit code 2, not a Python traceback."""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Callable


def describe_os_error(exc: OSError) -> str:
    """``<path>: <reason>`` (both paths of a rename or copy), or the error as Python words it."""
    if exc.filename is None:
        return str(exc)
    if isinstance(exc, FileExistsError) and not Path(exc.filename).is_dir():  # mkdir over a file
        return f"{exc.filename}: is a file, not a folder"
    where = str(exc.filename) if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
    return f"{where}: {exc.strerror or exc}"


def file_errors_as_one_line(main: Callable[..., int]) -> Callable[..., int]:
    """Wrap a tool's ``main``: an :class:`OSError` that reaches it is printed as ``error: <path>:
    <reason>`` on stderr and the tool returns 2 (a run folder may be left half written)."""

    @functools.wraps(main)
    def wrapper(*args, **kwargs) -> int:
        try:
            return main(*args, **kwargs)
        except OSError as exc:
            print(f"error: {describe_os_error(exc)}", file=sys.stderr)
            return 2

    return wrapper
