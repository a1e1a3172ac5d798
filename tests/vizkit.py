"""Helpers for the viz tests: a synthetic walker, a headless browser, canvas probes.

Not a conftest (the root conftest is imported by name elsewhere); test modules import
what they need from here, fixtures included.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton

ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition")

# name, parent, offset (cm, Y up, facing +Z)
_JOINTS = [
    ("Hips", None, (0, 95, 0)),
    ("Spine", "Hips", (0, 10, 0)),
    ("Chest", "Spine", (0, 15, 0)),
    ("Neck", "Chest", (0, 22, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("Head_End", "Head", (0, 16, 0)),
]
# Depth-first order, as a BVH file lists them: arms under the chest, then legs.
for _side, _sx in (("Left", 1), ("Right", -1)):
    _JOINTS += [
        (f"{_side}Shoulder", "Chest", (_sx * 6, 18, 0)),
        (f"{_side}Arm", f"{_side}Shoulder", (_sx * 12, 0, 0)),
        (f"{_side}ForeArm", f"{_side}Arm", (0, -28, 0)),
        (f"{_side}Hand", f"{_side}ForeArm", (0, -25, 0)),
        (f"{_side}Hand_End", f"{_side}Hand", (0, -9, 0)),
    ]
for _side, _sx in (("Left", 1), ("Right", -1)):
    _JOINTS += [
        (f"{_side}UpLeg", "Hips", (_sx * 9, 0, 0)),
        (f"{_side}Leg", f"{_side}UpLeg", (0, -43, 0)),
        (f"{_side}Foot", f"{_side}Leg", (0, -42, 0)),
        (f"{_side}ToeBase", f"{_side}Foot", (0, -8, 12)),
        (f"{_side}ToeBase_End", f"{_side}ToeBase", (0, 0, 6)),
    ]


def humanoid() -> Skeleton:
    """A 26-joint (6 End Sites) Y-up human in centimetres with CMU/Mixamo-like names."""
    names = [n for n, _, _ in _JOINTS]
    parents = [-1 if p is None else names.index(p) for _, p, _ in _JOINTS]
    offsets = np.array([o for _, _, o in _JOINTS], dtype=np.float64)
    ends = np.array([n.endswith("_End") for n in names])
    channels = tuple((POS + ROT) if j == 0 else (() if ends[j] else ROT)
                     for j in range(len(names)))
    return Skeleton(tuple(names), parents, offsets, channels, ends)


def walk(n_frames: int = 120, fps: float = 30.0, *, speed_cm_s: float = 120.0,
         stride_hz: float = 1.0, swing_deg: float = 25.0, up: str = "y",
         heading_deg: float = 0.0) -> Motion:
    """A walk-like clip: root moving forward, legs and arms swinging in antiphase.

    ``up="z"`` rotates the whole clip so the body stands along +Z (a Z-up file).
    """
    sk = humanoid()
    t = np.arange(n_frames) / fps
    phase = 2 * np.pi * stride_hz * t
    rot = quat.identity((n_frames, sk.n_joints))
    idx = {n: j for j, n in enumerate(sk.names)}
    x_axis = np.array([1.0, 0.0, 0.0])

    def about_x(deg):
        return quat.from_axis_angle(x_axis, np.radians(deg))

    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        s = sign * np.sin(phase)
        rot[:, idx[f"{side}UpLeg"]] = about_x(-swing_deg * s)
        # the knee bends while its leg swings forward
        rot[:, idx[f"{side}Leg"]] = about_x(35.0 * np.maximum(0.0, sign * np.cos(phase)))
        rot[:, idx[f"{side}Arm"]] = about_x(0.8 * swing_deg * s)
        rot[:, idx[f"{side}ForeArm"]] = about_x(np.full(n_frames, -20.0))
    root = np.zeros((n_frames, 3))
    root[:, 1] = 95.0 + 2.0 * np.cos(2 * phase)
    root[:, 2] = speed_cm_s * t
    heading = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(heading_deg))
    root = quat.mul_vec(heading, root)
    rot[:, 0] = quat.mul(heading, rot[:, 0])
    if up == "z":
        to_z = quat.from_axis_angle(x_axis, np.pi / 2)  # +Y -> +Z
        root = quat.mul_vec(to_z, root)
        rot[:, 0] = quat.mul(to_z, rot[:, 0])
    return Motion.from_rotations(sk, quat.normalize(rot), 1.0 / fps, root_positions=root)


# ----------------------------------------------------------------------- browser

def _browser_required() -> bool:
    """True in CI (``CI=true``) or when ``.ci/run`` says so."""
    return any(os.environ.get(k, "").lower() in ("1", "true", "yes")
               for k in ("CI", "MOCAPCLI_REQUIRE_BROWSER"))


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium per test module. Missing Chromium fails the tests in CI
    (``CI=true`` or ``MOCAPCLI_REQUIRE_BROWSER=1``, set by ``.ci/run``, which installs
    it) and skips them elsewhere."""
    from mocapcli.viz.chromium import Browser, ChromiumError, find_chromium

    try:
        find_chromium()
    except ChromiumError as err:
        if _browser_required():
            pytest.fail(f"CI needs headless Chromium for the browser tests: {err}")
        pytest.skip(str(err))
    with Browser() as b:
        yield b
        close_pages(b)


class Player:
    """A page showing one rendered HTML file, with probes for the tests."""

    def __init__(self, page, url: str, load_seconds: float):
        self.page = page
        self.url = url
        self.load_seconds = load_seconds

    def js(self, expression: str):
        return self.page.evaluate(expression)

    def state(self) -> dict:
        return self.js("mocapView.state()")

    def canvas_hash(self) -> int:
        """FNV-1a over the canvas pixels: equal hashes, equal pictures."""
        return self.js("""(() => {
            const c = document.getElementById('view');
            const img = c.getContext('2d').getImageData(0, 0, c.width, c.height);
            const d = new Uint32Array(img.data.buffer);
            let h = 2166136261;
            for (let i = 0; i < d.length; i++) { h ^= d[i]; h = Math.imul(h, 16777619) >>> 0; }
            return h;
        })()""")

    def colour_counts(self, colours: dict[str, list[tuple[int, int, int]]], *,
                      region: str = "all", tol: int = 3) -> dict[str, int]:
        """Pixels of the main canvas within ``tol`` of any of each named colour list,
        in the whole canvas or its ``"left"``/``"right"`` half."""
        import json

        return self.js(f"""(() => {{
            const groups = {json.dumps(colours)}, tol = {tol}, region = {json.dumps(region)};
            const c = document.getElementById('view');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            const out = {{}};
            for (const k in groups) out[k] = 0;
            const x0 = region === 'right' ? c.width >> 1 : 0;
            const x1 = region === 'left' ? c.width >> 1 : c.width;
            for (let y = 0; y < c.height; y++) for (let x = x0; x < x1; x++) {{
                const i = 4 * (y * c.width + x);
                for (const k in groups) for (const g of groups[k]) {{
                    if (Math.abs(d[i] - g[0]) <= tol && Math.abs(d[i + 1] - g[1]) <= tol &&
                        Math.abs(d[i + 2] - g[2]) <= tol) {{ out[k]++; break; }}
                }}
            }}
            return out;
        }})()""")

    def non_background(self) -> int:
        """Pixels that are not the page background colour."""
        return self.js("""(() => {
            const c = document.getElementById('view');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 0; i < d.length; i += 4)
                if (d[i] !== 0xf3 || d[i + 1] !== 0xf3 || d[i + 2] !== 0xf0) n++;
            return n;
        })()""")

    def next_frames(self, n: int = 2) -> None:
        """Wait for ``n`` animation frames (so a queued redraw has happened).

        Only the front tab gets animation frames, so this page is brought forward."""
        self.page.call("Page.bringToFront")
        self.js(f"new Promise(r => {{ let k = {int(n)}; const f = () => (--k > 0 ? "
                "requestAnimationFrame(f) : r(true)); requestAnimationFrame(f); })")

    def rect(self, element_id: str) -> dict:
        return self.js(f"(() => {{ const r = document.getElementById('{element_id}')"
                       ".getBoundingClientRect(); return {x: r.x, y: r.y, w: r.width, "
                       "h: r.height}; })()")

    def click(self, x: float, y: float) -> None:
        self.page.mouse("mouseMoved", x, y)
        self.page.mouse("mousePressed", x, y, button="left", clickCount=1, buttons=1)
        self.page.mouse("mouseReleased", x, y, button="left", clickCount=1)


def close_pages(browser) -> None:
    """Close every tab the tests opened (between tests, so tabs do not pile up)."""
    from mocapcli.viz.chromium import ChromiumError

    for info in browser.call("Target.getTargets")["targetInfos"]:
        if info["type"] == "page" and info["url"] != "about:blank":
            try:
                browser.call("Target.closeTarget", {"targetId": info["targetId"]})
            except ChromiumError:
                pass  # already closing


def open_player(browser, html_text: str, folder: Path, *, fragment: str = "",
                width: int = 1000, height: int = 640, name: str = "view.html") -> Player:
    path = folder / name
    path.write_text(html_text, encoding="utf-8")
    page = browser.new_page(width, height)
    url = path.as_uri() + (f"#{fragment}" if fragment else "")
    seconds = page.navigate(url)
    page.wait_for("document.documentElement.getAttribute('data-ready') === '1'"
                  " || document.getElementById('error').textContent !== ''", timeout=30)
    return Player(page, path.as_uri(), seconds)


def tints(hex_colour: str) -> list[tuple[int, int, int]]:
    """The three shades player.js draws a motion in: centre, left (lighter), right
    (darker): the same mixing as its ``tint``."""
    n = int(hex_colour[1:], 16)
    c = [(n >> 16) & 255, (n >> 8) & 255, n & 255]

    def mix(target, a):
        return tuple(int(np.floor(v + (target - v) * a + 0.5)) for v in c)

    return [tuple(c), mix(255, 0.45), mix(0, 0.25)]


def chromium_available() -> bool:
    from mocapcli.viz.chromium import ChromiumError, find_chromium

    try:
        find_chromium()
        return True
    except ChromiumError:
        return False


__all__ = ["humanoid", "walk", "browser", "Player", "open_player", "close_pages", "tints",
           "chromium_available"]
