"""How the scripts parse options and end: one line on stderr and exit status 2 for any bad
option, output path or project error.

Every script builds its parser with :class:`ArgumentParser`, gives each number option a
range-checked type (:func:`integer`, :func:`real`), each output a checked path type
(:func:`output_file`, :func:`output_dir`), and runs its body through :func:`run_cli`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path

from exo_ctrl.exceptions import ExoCtrlError


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose errors are one line ``error: ...`` on stderr and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print ``error: message`` on one line and exit with status 2."""
        self.exit(2, f"error: {message.splitlines()[0] if message else 'bad arguments'} "
                     f"(see {self.prog} --help)\n")


def integer(minimum: int | None = None, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer within [minimum, maximum]."""
    lo = "-inf" if minimum is None else str(minimum)
    hi = "inf" if maximum is None else str(maximum)

    def parse(text: str) -> int:
        try:
            n = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got "
                                             f"{text!r}") from None
        if (minimum is not None and n < minimum) or (maximum is not None and n > maximum):
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {n}")
        return n

    parse.__name__ = "integer"
    return parse


def real(minimum: float | None = None, maximum: float | None = None, *,
         above: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number within [minimum, maximum] (> minimum if ``above``)."""
    lo = "-inf" if minimum is None else f"{minimum:g}"
    hi = "inf" if maximum is None else f"{maximum:g}"
    want = f"a finite number {'in (' if above else 'in ['}{lo}, {hi}]"

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        bad_lo = minimum is not None and (x <= minimum if above else x < minimum)
        if not math.isfinite(x) or bad_lo or (maximum is not None and x > maximum):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return x

    parse.__name__ = "number"
    return parse


def _writable_ancestor(path: Path) -> Path:
    """The nearest existing ancestor folder of ``path``, checked to be a writable folder."""
    anc = path.parent if str(path.parent) else Path(".")
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {path}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot create {path}: {anc} is not writable")
    return anc


def output_file(text: str) -> Path:
    """An argparse type: a file that can be written (not a folder; its folder writable)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file path, got ''")
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder; expected a file path")
    if path.exists() and (not path.is_file() or not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text} exists and is not a writable file")
    _writable_ancestor(path)
    return path


def output_dir(text: str) -> Path:
    """An argparse type: a folder that exists or can be created, and can be written."""
    if not text:
        raise argparse.ArgumentTypeError("expected a folder path, got ''")
    path = Path(text)
    if path.exists():
        if not path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{text} is not a writable folder")
        return path
    _writable_ancestor(path / "x")
    return path


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None) -> int:
    """Run a script's ``main(argv)``; every failure a user can cause ends with exit status 2.

    A project error (:class:`~exo_ctrl.exceptions.ExoCtrlError`: bad file, unreachable
    pose, ...) and an operating-system error (an output that cannot be written: disk
    full, read-only file system) print one line ``error: ...`` on stderr; argparse's
    errors (bad option values, through :class:`ArgumentParser`) already did and exit 2.

    Args:
        main: The script's body, returning its exit status.
        argv: Command-line arguments (None: ``sys.argv[1:]``).

    Returns:
        The exit status: ``main``'s, or 2 for a bad option or a project or OS error.
    """
    try:
        return main(argv)
    except ExoCtrlError as err:
        print(f"error: {str(err).splitlines()[0] if str(err) else type(err).__name__}",
              file=sys.stderr)
        return 2
    except OSError as err:
        where = f" {err.filename}" if getattr(err, "filename", None) else ""
        print(f"error: cannot access{where}: {err.strerror or err}", file=sys.stderr)
        return 2
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return 0 if exc.code is None else exc.code
        print(f"error: {exc.code}", file=sys.stderr)
        return 2
