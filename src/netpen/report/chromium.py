"""Headless Chromium for report.html: where it is, and the flags that make it work here.

The report test opens the page in it, the console's browser test drives it through
Playwright (:func:`launch_chromium`) and the screenshot scripts
(``benchmarks/screenshot_report.py``, ``benchmarks/screenshot_console.py``) photograph it; all
use these flags. Background networking is off (this machine's network is closed: Chromium's
own connections would be refused, many at a time), and WebGL is software (SwiftShader): the
3-D scene is a WebGL canvas and stays blank without it.
"""

from __future__ import annotations

import shutil

HEADLESS_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_executable() -> str | None:
    """The Chromium (or Chrome) executable on PATH, or None.

    Returns
    -------
    str or None
        Its path.
    """
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def launch_chromium(playwright):
    """Headless Chromium from the system (no ``playwright install``), with :data:`HEADLESS_FLAGS`.

    Parameters
    ----------
    playwright : playwright.sync_api.Playwright
        A started Playwright.

    Returns
    -------
    playwright.sync_api.Browser
        The browser.

    Raises
    ------
    RuntimeError
        No Chromium on PATH.
    """
    exe = chromium_executable()
    if exe is None:
        raise RuntimeError("no chromium on PATH")
    args = [f for f in HEADLESS_FLAGS if f != "--headless"]  # Playwright adds its own headless switch
    return playwright.chromium.launch(executable_path=exe, args=args, headless=True)
