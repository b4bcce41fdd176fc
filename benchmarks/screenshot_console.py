"""Photograph the console against ``netpen sil`` (docs/img/console-*.png).

    .venv/bin/python benchmarks/screenshot_console.py [--out docs/img] [--rate 4] [--follow-s 70]

Starts ``netpen sil`` in its own process on ephemeral loopback ports, flies the default
scenario's brain against it with ``run_live(viewers=[Console(port=0)])`` in a thread, opens
the page in headless Chromium (Playwright, the system's ``chromium``) and saves
``console-following.png`` once net following has run ``--follow-s`` simulated seconds,
``console-hold.png`` after a click on "hold" and a depth below the net's foot (refused with its
reason), then ``console-aborted.png`` after "abort to surface" and a "resume" (refused until
the operator re-arms). Everything stops by itself. The README and docs/console.md show the
three pictures.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from netpen.console.server import Console
from netpen.report.chromium import launch_chromium
from netpen.sil.process import start_sil, stop_sil

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Run sil + live + console and save the screenshots (module notes).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (``sys.argv[1:]`` when None).

    Returns
    -------
    int
        Exit status (0: the three pictures written).
    """
    from playwright.sync_api import sync_playwright

    from netpen.live import run_live
    from netpen.scenario import default_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    ap.add_argument("--rate", type=float, default=4.0)
    ap.add_argument("--follow-s", type=float, default=70.0, help="simulated seconds of net following first")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        proc, ports = start_sil(args.rate, Path(tmp) / "truth.parquet")
        stop = threading.Event()
        console = Console(port=0, say=print)
        run = threading.Thread()
        try:
            if set(ports) != {"A50 JSON", "MAVLink"}:
                print(f"netpen sil did not start: {ports}", file=sys.stderr)
                return 1
            run = threading.Thread(
                target=run_live,
                args=(
                    default_scenario(),
                    f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
                    f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
                    Path(tmp) / "run",
                    args.rate,
                    args.follow_s + 120.0,
                ),
                kwargs={"stop": stop, "viewers": [console]},
                daemon=True,
            )
            run.start()
            if not console.ready.wait(60.0):
                return 1
            with sync_playwright() as pw:
                browser = launch_chromium(pw)
                page = browser.new_page(viewport={"width": 1500, "height": 1000})
                page.goto(console.url)
                t_follow = None
                limit = time.monotonic() + (args.follow_s + 120.0) / args.rate + 30.0
                while time.monotonic() < limit:
                    row = page.evaluate("window.netpenConsole.lastRow || null")
                    if row and row.get("phase") == "follow":
                        t_follow = t_follow if t_follow is not None else row["t_s"]
                        if row["t_s"] - t_follow >= args.follow_s:
                            break
                    time.sleep(0.2)
                page.screenshot(path=str(args.out / "console-following.png"))
                page.click("#btn-hold")
                page.fill("#in-depth", "100")  # below the net's foot: refused, with the reason
                page.click("#btn-set-depth")
                time.sleep(8.0 / args.rate)
                page.screenshot(path=str(args.out / "console-hold.png"))
                page.click("#btn-abort")
                time.sleep(20.0 / args.rate)  # on the way up
                page.click("#btn-resume")  # refused after an abort until the operator re-arms
                time.sleep(4.0 / args.rate)
                page.screenshot(path=str(args.out / "console-aborted.png"))
                browser.close()
        finally:
            stop.set()
            if run.is_alive():
                run.join(30.0)  # the run closes its files (and the console) before the folder goes
            stop_sil(proc)
    print(f"wrote console-following.png, console-hold.png and console-aborted.png in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
