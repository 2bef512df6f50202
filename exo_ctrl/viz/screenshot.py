"""Screenshots of exported viewer pages in headless Chromium, rendered through software WebGL.

The page is opened from file:// in a fresh, empty browser profile with
networking services off and every host name unresolvable (so a page that needs
the network shows it), WebGL on SwiftShader (no GPU needed), and a virtual
time budget so that the scene has rendered when the screenshot is taken.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from exo_ctrl.exceptions import InvalidInputError, OptionalDependencyError, ViewerError

#: Program names tried in order; the environment variable EXO_CTRL_CHROMIUM overrides them.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_HINT = "apt-get install -y chromium (Debian/Ubuntu), or set EXO_CTRL_CHROMIUM=/path/to/it"
CHROMIUM_ENV = "EXO_CTRL_CHROMIUM"


def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) program, or None if there is none."""
    forced = os.environ.get(CHROMIUM_ENV)
    if forced:
        return shutil.which(forced)
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_command(chromium: str, page: Path, png: Path, profile: Path, *, width: int,
                     height: int, budget_ms: int) -> list[str]:
    """The headless Chromium command line that screenshots ``page`` into ``png``."""
    return [
        chromium, "--headless", "--no-sandbox",
        "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run", "--hide-scrollbars",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # no name resolves: the page must need no network
        f"--user-data-dir={profile}",
        f"--virtual-time-budget={budget_ms}",
        f"--window-size={width},{height}",
        f"--screenshot={png}",
        page.resolve().as_uri(),
    ]


def screenshot_page(html_path: str | Path, png_path: str | Path, *, width: int = 900,
                    height: int = 700, budget_ms: int = 5000, chromium: str | None = None,
                    timeout_s: float = 120.0) -> Path:
    """Render a page from file:// in headless Chromium and save a PNG screenshot.

    Args:
        html_path: The page (e.g. from :meth:`exo_ctrl.viz.ArmViewer.save_html`).
        png_path: Where to write the screenshot.
        width, height: Window size [px] (the screenshot's size).
        budget_ms: Virtual time [ms] the page runs before the screenshot.
        chromium: The browser program; None finds one (:func:`find_chromium`).
        timeout_s: Wall-clock limit [s] for the browser.

    Returns:
        The PNG path.

    Raises:
        InvalidInputError: The page does not exist or a size is not positive.
        OptionalDependencyError: No Chromium program is available.
        ViewerError: The browser failed, timed out or wrote no image.
    """
    page = Path(html_path)
    if not page.is_file():
        raise InvalidInputError(f"page {page} does not exist", name="html_path", value=str(page))
    if int(width) <= 0 or int(height) <= 0 or int(budget_ms) < 0:
        raise InvalidInputError(f"width and height must be > 0 and budget_ms >= 0, got "
                                f"{width}, {height}, {budget_ms}", name="width")
    program = chromium or find_chromium()
    if program is None:
        raise OptionalDependencyError("chromium", CHROMIUM_HINT, feature="page screenshots")
    png = Path(png_path)
    png.parent.mkdir(parents=True, exist_ok=True)
    if png.exists():
        png.unlink()
    with tempfile.TemporaryDirectory(prefix="exo_ctrl_chromium_") as profile:
        cmd = chromium_command(program, page, png.resolve(), Path(profile), width=int(width),
                               height=int(height), budget_ms=int(budget_ms))
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s, check=False,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as err:
            raise ViewerError(f"{program} did not finish the screenshot within {timeout_s:g} s"
                              ) from err
        except OSError as err:
            raise ViewerError(f"cannot run {program}: {err}") from err
    made = png.is_file() and png.stat().st_size > 0
    if proc.returncode != 0 or not made:
        tail = " | ".join(proc.stderr.decode("utf-8", "replace").strip().splitlines()[-3:])
        raise ViewerError(f"{program} exited with status {proc.returncode} and "
                          f"{'a' if made else 'no'} screenshot of {page}: {tail or 'no output'}")
    return png
