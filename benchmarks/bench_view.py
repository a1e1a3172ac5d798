"""How fast `mocapcli view` pages are made and opened.

No peer writes a self-contained HTML player (pybvh, bvhsdk and bvh-tools animate in
matplotlib windows, BVHView is a native raylib program), so this prints absolute
figures rather than ratios: render_html time and page size for a 10,000-frame clip,
then, in headless Chromium, the time from navigation to the load event, the page's own
time from navigation start to its first drawn frame, and frames drawn per second while
playing. Median of 5 page loads.

Run: .venv/bin/python benchmarks/bench_view.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from vizkit import walk  # noqa: E402

from mocapcli.viz.chromium import Browser  # noqa: E402
from mocapcli.viz.html import render_html  # noqa: E402

FRAMES = 10_000
LOADS = 5


def main() -> None:
    motion = walk(FRAMES, fps=120.0)
    t = time.perf_counter()
    page = render_html([motion], ["long"])
    render_s = time.perf_counter() - t
    print(f"clip: {FRAMES} frames x {motion.n_joints} joints")
    print(f"render_html: {render_s:.3f} s, page {len(page) / 1e6:.2f} MB")
    folder = Path(tempfile.mkdtemp(prefix="bench-view-"))
    path = folder / "long.html"
    path.write_text(page, encoding="utf-8")
    navs, firsts, inits = [], [], []
    with Browser() as browser:
        for _ in range(LOADS):
            tab = browser.new_page(1200, 700)
            navs.append(tab.navigate(path.as_uri()))
            tab.wait_for("window.mocapView")
            firsts.append(tab.evaluate("mocapView.loadMs"))
            inits.append(tab.evaluate("mocapView.initMs"))
            if _ < LOADS - 1:
                browser.call("Target.closeTarget", {"targetId": tab.target})
        tab.call("Page.bringToFront")
        tab.key(" ", code="Space", key_code=32, text=" ")
        d0 = tab.evaluate("mocapView.state().draws")
        time.sleep(2.0)
        d1 = tab.evaluate("mocapView.state().draws")
        problems = tab.problems()
    print(f"navigate to load event: median {statistics.median(navs):.3f} s "
          f"(min {min(navs):.3f}, max {max(navs):.3f})")
    print(f"page start to first frame: median {statistics.median(firsts):.0f} ms; "
          f"of which decode + first draw {statistics.median(inits):.0f} ms")
    print(f"playing: {(d1 - d0) / 2.0:.0f} frames drawn per second")
    if problems:
        print("page problems:", problems)
        sys.exit(1)


if __name__ == "__main__":
    main()
