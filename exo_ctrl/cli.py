"""How the scripts end: a project error becomes exit status 2 and a one-line message."""

from __future__ import annotations

import sys
from collections.abc import Callable

from exo_ctrl.exceptions import ExoCtrlError


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None) -> int:
    """Run a script's ``main(argv)``; an ExoCtrlError prints ``error: ...`` on stderr, returns 2.

    Args:
        main: The script's body, returning its exit status.
        argv: Command-line arguments (None: ``sys.argv[1:]``).

    Returns:
        The exit status: ``main``'s, or 2 for a project error (bad file, unreachable pose, ...).
    """
    try:
        return main(argv)
    except ExoCtrlError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
