#!/usr/bin/env python3
# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
r"""
Screenshots of a web page in headless Chromium, e.g. of the served monitoring screen.

The manual check that ``rerun_mode:=serve`` draws the live data in a browser (issue 17).

::

    pip install playwright          # a scratch venv is enough; uses the system Chromium
    python scripts/browser_shot.py \\
        'http://127.0.0.1:9090/?url=rerun%2Bhttp://127.0.0.1:9876/proxy&renderer=webgl' \\
        -o served.png --wait 180

Playwright (not a hand-written DevTools client) drives the browser; no ``playwright
install`` is needed when ``--chromium`` (default ``/usr/bin/chromium``) exists.  On a
machine without a GPU the web viewer runs on SwiftShader: ``renderer=webgl`` in the URL,
because SwiftShader's WebGPU refuses the viewer's 32 MiB buffers ("Rerun has crashed").
A software-rendered first frame takes minutes on a loaded 2-core machine, hence the long
``--wait``.  Console errors are printed, and a picture is saved every ``--every`` seconds
(``served.00.png``, ...), the last one also as ``-o``.  Not part of the test suite: CI has
neither Chromium nor Playwright.
"""

import argparse
from pathlib import Path
import shutil
import sys
import time


def main(argv: list) -> int:
    """Open the page, wait, save pictures; return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    ap.add_argument('url')
    ap.add_argument('-o', '--output', type=Path, required=True)
    ap.add_argument('--wait', type=float, default=180.0, help='seconds to keep the page open')
    ap.add_argument('--every', type=float, default=30.0, help='seconds between pictures')
    ap.add_argument('--chromium', default='/usr/bin/chromium')
    ap.add_argument('--size', default='1600x1000')
    args = ap.parse_args(argv)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print('browser_shot: needs playwright (pip install playwright)', file=sys.stderr)
        return 2
    width, height = (int(v) for v in args.size.split('x'))
    flags = ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader']
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=args.chromium, args=flags)
        page = browser.new_page(viewport={'width': width, 'height': height})
        page.on('console', lambda m: m.type == 'error' and print('console:', m.text[:300]))
        page.on('pageerror', lambda e: print('page error:', str(e)[:300]))
        page.goto(args.url)
        start, k, last = time.monotonic(), 0, None
        while time.monotonic() - start < args.wait:
            page.wait_for_timeout(1000.0 * min(args.every, args.wait))
            last = args.output.with_name(f'{args.output.stem}.{k:02d}.png')
            page.screenshot(path=str(last))
            print(f'{last} at {time.monotonic() - start:.0f} s', flush=True)
            k += 1
        browser.close()
    if last is not None:
        shutil.copyfile(last, args.output)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
