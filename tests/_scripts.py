"""Load a script of ``scripts/`` as a module, for the tests that call its ``main``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def load_script(name: str, module_name: str | None = None) -> ModuleType:
    """``scripts/<name>.py`` as a fresh module, registered in ``sys.modules``.

    Registered under ``module_name`` (default ``name``) so that dataclasses and pickling
    can look the module up.
    """
    spec = importlib.util.spec_from_file_location(module_name or name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod
