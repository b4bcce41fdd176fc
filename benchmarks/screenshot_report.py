"""Screenshots of a run's report.html for the README, taken with headless Chromium.

    python benchmarks/screenshot_report.py                              # the default run
    python benchmarks/screenshot_report.py runs/inspection/report.html  # a report made already

writes ``docs/images/report-top.png`` (the verdict, the metrics and the 3-D scene)
and ``docs/images/report-timeline.png`` (the timeline and the time plots). Without a
report it first makes the default run, ``netpen inspect``, in a temporary folder
(``--run-dir`` keeps it), so the pictures show what the current code makes. Only the
``chromium`` command line is used (no playwright). Headless Chromium's
``--screenshot`` draws the top of the page, and scrolling to an anchor leaves it
blank, so the second shot opens a temporary copy of the page in which a script
removes what comes before the ``#timeline`` section. PNGs above ``--max-kb`` are
reduced to a 256-colour palette, which keeps plots and text sharp.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from netpen.report.chromium import HEADLESS_FLAGS, chromium_executable

ROOT = Path(__file__).resolve().parents[1]
SHOTS = (("report-top.png", ""), ("report-timeline.png", "timeline"))


def chromium() -> str:
    """The Chromium executable."""
    found = chromium_executable()
    if found is None:
        raise SystemExit("no Chromium found (apt-get install chromium)")
    return found


def screenshot(report: Path, png: Path, anchor: str = "", width: int = 1400, height: int = 1000) -> None:
    """Render ``report`` (from ``anchor`` on, when given) into ``png``.

    Parameters
    ----------
    report : Path
        The report.html.
    png : Path
        Where the screenshot goes.
    anchor : str
        The id of the element the shot starts at, or "" for the top of the page.
    width, height : int
        The window size [px].
    """
    with tempfile.TemporaryDirectory() as tmp:
        page = report
        if anchor:
            page = Path(tmp) / "report.html"
            page.write_text(
                report.read_text().replace("</body>", START_AT.replace("ANCHOR", anchor) + "</body>")
            )
        _shoot(page.resolve().as_uri(), png, Path(tmp) / "profile", width, height)
    if not png.is_file():
        raise SystemExit(f"Chromium wrote no {png}")


# runs after every plot has drawn: drop the page's top-level blocks before the anchor's
START_AT = """<script>
(function () {
  var el = document.getElementById('ANCHOR');
  while (el && el.parentElement && el.parentElement.tagName !== 'MAIN') { el = el.parentElement; }
  while (el && el.previousElementSibling) { el.previousElementSibling.remove(); }
  window.dispatchEvent(new Event('resize'));
})();
</script>
"""


def _shoot(url: str, png: Path, profile: Path, width: int, height: int) -> None:
    cmd = [
        chromium(),
        *HEADLESS_FLAGS,
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--window-size={width},{height}",
        "--virtual-time-budget=15000",  # let plotly draw before the shot
        f"--screenshot={png.resolve()}",
        url,
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)


def shrink(png: Path, max_kb: int) -> None:
    """Reduce ``png`` to a 256-colour palette when it is larger than ``max_kb``."""
    if png.stat().st_size <= max_kb * 1024:
        return
    from PIL import Image

    with Image.open(png) as im:
        small = im.convert("RGB").quantize(
            colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
        )
    small.save(png, optimize=True)


def default_run(run_dir: Path) -> Path:
    """Make the default run, ``netpen inspect --out run_dir``, and return its report.html.

    The command line itself runs (this interpreter, so the same netpen and environment),
    exactly as a user would make the report.

    Parameters
    ----------
    run_dir : Path
        The run's folder (netpen replaces a previous run's files there).

    Returns
    -------
    Path
        The report.
    """
    cmd = [sys.executable, "-c", "from netpen.cli import app; app()", "inspect", "--out", str(run_dir)]
    print(f"running netpen inspect --out {run_dir}", file=sys.stderr)
    subprocess.run(cmd, check=True)
    return run_dir / "report.html"


def main(argv: list[str] | None = None) -> int:
    """Take both screenshots (making the default run first when no report is given); returns
    the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, nargs="?", default=None, help="report.html [the default run's]")
    ap.add_argument(
        "--run-dir", type=Path, default=None, help="keep the default run here [a temporary folder]"
    )
    ap.add_argument("--out-dir", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=1000)
    ap.add_argument("--max-kb", type=int, default=380)
    args = ap.parse_args(argv)
    if args.report is not None and args.run_dir is not None:
        ap.error("give a report or --run-dir, not both")
    with tempfile.TemporaryDirectory() as tmp:
        report = args.report
        if report is None:
            report = default_run(args.run_dir or Path(tmp) / "inspection")
        if not report.is_file():
            print(f"{report}: no such report (run `netpen inspect --out runs/inspection`)", file=sys.stderr)
            return 1
        args.out_dir.mkdir(parents=True, exist_ok=True)
        for name, anchor in SHOTS:
            png = args.out_dir / name
            screenshot(report, png, anchor, args.width, args.height)
            shrink(png, args.max_kb)
            print(f"{png} ({png.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
