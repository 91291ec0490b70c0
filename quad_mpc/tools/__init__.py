"""The command-line tools: analyze, reproduce, campaign (and their shared console)."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["FILE_WIDTH", "console"]

#: Columns of a progress or table line written to a file or pipe: rich's default for a
#: non-terminal is 80, which cut a run's name and its figures (``complex_helix_fast_nodis...``).
FILE_WIDTH = 200


def console(stderr: bool = True) -> Any:
    """A ``rich.console.Console`` on stderr (or stdout): the terminal's width on a terminal,
    :data:`FILE_WIDTH` columns when written to a file or a pipe.

    Examples
    --------
    >>> import io, contextlib
    >>> with contextlib.redirect_stderr(io.StringIO()):
    ...     console().width
    200
    """
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else FILE_WIDTH)
