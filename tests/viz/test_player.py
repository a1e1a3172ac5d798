"""The HTML player in headless Chromium: loads clean, draws, plays, responds.

These drive the real page through the DevTools protocol (mouse and keys as a person
would use them) and read the canvas pixels back.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import vizkit
from vizkit import close_pages, open_player, tints, walk

from mocapcli.cli.view import foot_contacts
from mocapcli.core.units import resolve_units
from mocapcli.viz.html import PALETTE, render_html

pytestmark = pytest.mark.browser
browser = vizkit.browser  # the fixture

#: Pixels of a skeleton's own colours in a 1000x640 view: a body about 300 px tall
#: drawn with 3-6 px bones covers a few thousand; 150 is far above antialiasing noise
#: and far below any visible skeleton.
MIN_SKELETON_PIXELS = 150
CONTACT_RGB = (0xD7, 0x26, 0x3D)
#: Smoke bound for opening a 10,000-frame clip (it takes a fraction of a second).
LOAD_BOUND_S = 5.0


def detected(motions) -> list[dict[str, np.ndarray]]:
    """The contacts ``view --contacts`` detects and passes in, per motion."""
    return [foot_contacts(m, resolve_units(m)) for m in motions]


@pytest.fixture(autouse=True)
def _fresh_tabs(browser):
    yield
    close_pages(browser)


@pytest.fixture()
def two_walks():
    return [walk(90), walk(90, heading_deg=30.0, stride_hz=1.3)]


def test_loads_without_errors_or_requests(browser, tmp_path, two_walks):
    page = render_html(two_walks, ["a", "b"], contacts=detected(two_walks))
    p = open_player(browser, page, tmp_path)
    assert p.page.problems() == []
    assert p.page.requests() == [p.url]  # the document itself, nothing else
    # and the page reports no error of its own
    assert p.js("document.getElementById('error').textContent") == ""


def test_canvas_is_not_blank(browser, tmp_path):
    p = open_player(browser, render_html([walk(30)]), tmp_path)
    counts = p.colour_counts({"body": tints(PALETTE[0])})
    assert counts["body"] > MIN_SKELETON_PIXELS
    assert p.non_background() > 5 * MIN_SKELETON_PIXELS  # grid, shadow, trail too


def test_slider_changes_the_frame_shown(browser, tmp_path):
    p = open_player(browser, render_html([walk(120)]), tmp_path)
    before = p.canvas_hash()
    assert p.state()["frames"] == [0]
    r = p.rect("slider")
    p.click(r["x"] + 0.75 * r["w"], r["y"] + r["h"] / 2)
    p.next_frames()
    frame = p.state()["frames"][0]
    assert 80 <= frame <= 100  # three quarters of 120 frames, within the thumb's width
    assert p.js("document.getElementById('clock').textContent").startswith(f"frame {frame + 1} /")
    assert p.canvas_hash() != before


def test_playing_advances_frames_and_pausing_stops(browser, tmp_path):
    p = open_player(browser, render_html([walk(300)]), tmp_path)
    r = p.rect("play")
    p.click(r["x"] + r["w"] / 2, r["y"] + r["h"] / 2)
    p.next_frames(3)
    first = p.state()
    time.sleep(0.4)
    p.next_frames(2)
    second = p.state()
    assert second["playing"]
    assert second["frames"][0] > first["frames"][0]
    h1 = p.canvas_hash()
    time.sleep(0.2)
    p.next_frames(2)
    assert p.canvas_hash() != h1
    p.page.key(" ", code="Space", key_code=32, text=" ")
    p.next_frames(2)
    paused = p.state()
    assert not paused["playing"]
    time.sleep(0.2)
    p.next_frames(2)
    assert p.state()["frames"] == paused["frames"]


def test_loop_wraps_and_no_loop_stops_at_the_end(browser, tmp_path):
    p = open_player(browser, render_html([walk(20)]), tmp_path)
    p.js("document.getElementById('speed').value = '4';"
         "document.getElementById('speed').dispatchEvent(new Event('change'))")
    p.page.key("End", key_code=35)
    p.page.key(" ", code="Space", key_code=32, text=" ")
    # At 4x a 20-frame clip at 30 fps lasts 0.175 s: within a second it has wrapped
    # from its last frames back to its first ones several times.
    seen = []
    for _ in range(20):
        p.next_frames(2)
        s = p.state()
        assert s["playing"]
        seen.append(s["frames"][0])
        time.sleep(0.05)
    assert any(b < a for a, b in zip(seen, seen[1:], strict=False)), seen
    p.page.key("l", code="KeyL", key_code=76, text="l")
    p.page.wait_for("!mocapView.state().playing", timeout=10)
    s = p.state()
    assert not s["loop"] and s["frames"] == [19]


def test_keys_step_frames(browser, tmp_path):
    p = open_player(browser, render_html([walk(60)]), tmp_path)
    p.page.key("ArrowRight", key_code=39)
    p.page.key("ArrowRight", key_code=39)
    p.next_frames()
    assert p.state()["frames"] == [2]
    p.page.key("End", key_code=35)
    p.next_frames()
    assert p.state()["frames"] == [59]
    p.page.key("Home", key_code=36)
    p.next_frames()
    assert p.state()["frames"] == [0]


def test_overlay_shows_two_skeletons_in_their_colours(browser, tmp_path, two_walks):
    one = open_player(browser, render_html(two_walks[:1]), tmp_path, name="one.html")
    two = open_player(browser, render_html(two_walks, ["a", "b"]), tmp_path, name="two.html")
    groups = {"first": tints(PALETTE[0]), "second": tints(PALETTE[1])}
    c1, c2 = one.colour_counts(groups), two.colour_counts(groups)
    assert c1["first"] > MIN_SKELETON_PIXELS and c1["second"] == 0
    assert c2["first"] > MIN_SKELETON_PIXELS and c2["second"] > MIN_SKELETON_PIXELS
    joints = two.js("mocapView.joints()")
    assert {j["motion"] for j in joints} == {0, 1}


def test_side_layout_puts_each_motion_in_its_own_viewport(browser, tmp_path, two_walks):
    p = open_player(browser, render_html(two_walks, ["a", "b"], layout="side"), tmp_path)
    groups = {"first": tints(PALETTE[0]), "second": tints(PALETTE[1])}
    left, right = p.colour_counts(groups, region="left"), p.colour_counts(groups, region="right")
    assert left["first"] > MIN_SKELETON_PIXELS and left["second"] == 0
    assert right["second"] > MIN_SKELETON_PIXELS and right["first"] == 0
    # V switches to overlay: both now share the centre of one view
    p.page.key("v", code="KeyV", key_code=86, text="v")
    p.next_frames()
    assert p.state()["layout"] == "overlay"


def test_hover_names_the_joint(browser, tmp_path):
    p = open_player(browser, render_html([walk(30)]), tmp_path)
    joints = p.js("mocapView.joints()")
    head = next(j for j in joints if j["name"] == "Head_End")
    p.page.mouse("mouseMoved", head["x"], head["y"])
    p.next_frames()
    assert p.js("mocapView.hover()")["name"] == "Head_End"
    assert p.js("document.getElementById('tip').textContent") == "Head_End"
    assert p.js("getComputedStyle(document.getElementById('tip')).display") == "block"


def test_drag_orbits_and_wheel_zooms(browser, tmp_path):
    p = open_player(browser, render_html([walk(30)]), tmp_path)
    cam0, h0 = p.state()["camera"], p.canvas_hash()
    p.page.mouse("mouseMoved", 300, 300)
    p.page.mouse("mousePressed", 300, 300, button="left", buttons=1, clickCount=1)
    p.page.mouse("mouseMoved", 420, 280, button="left", buttons=1)
    p.page.mouse("mouseReleased", 420, 280, button="left", clickCount=1)
    p.next_frames()
    cam1 = p.state()["camera"]
    assert cam1["yaw"] != pytest.approx(cam0["yaw"]) and cam1["pitch"] != cam0["pitch"]
    assert p.canvas_hash() != h0
    p.page.mouse("mouseWheel", 500, 300, deltaX=0, deltaY=300)
    p.next_frames()
    zoomed_out = p.state()["camera"]["dist"]
    assert zoomed_out > cam1["dist"]
    p.page.key("+", code="Equal", key_code=187, text="+")
    p.next_frames()
    assert p.state()["camera"]["dist"] < zoomed_out


def test_contacts_are_marked_on_the_ground_and_in_the_timeline(browser, tmp_path):
    motion = walk(60)
    planted = np.zeros(60, dtype=bool)
    planted[:30] = True
    with_c = open_player(browser, render_html([motion], contacts=[{"LeftFoot": planted}]),
                         tmp_path, name="c.html", fragment="frame=10")
    without = open_player(browser, render_html([motion]), tmp_path, name="n.html",
                          fragment="frame=10")
    red = {"contact": [CONTACT_RGB]}
    assert with_c.colour_counts(red)["contact"] > 20
    assert without.colour_counts(red)["contact"] == 0
    assert with_c.rect("strip")["h"] > 0 and without.rect("strip")["h"] == 0
    # pressing C hides the markers
    with_c.page.key("c", code="KeyC", key_code=67, text="c")
    with_c.next_frames()
    assert with_c.colour_counts(red)["contact"] == 0


def test_z_up_clip_stands_upright(browser, tmp_path):
    p = open_player(browser, render_html([walk(30, up="z")]), tmp_path)
    joints = {j["name"]: j for j in p.js("mocapView.joints()")}
    # screen y grows downwards: the head is drawn well above the feet
    assert joints["Head_End"]["y"] + 150 < joints["LeftToeBase"]["y"]


def test_fragment_selects_frame_and_layout(browser, tmp_path, two_walks):
    p = open_player(browser, render_html(two_walks), tmp_path, fragment="frame=42&layout=side")
    s = p.state()
    assert s["frames"] == [41, 41] and s["layout"] == "side"


def test_ten_thousand_frames_load_fast(browser, tmp_path, capsys):
    motion = walk(10_000, fps=120.0)
    started = time.perf_counter()
    page = render_html([motion], ["long"])
    render_s = time.perf_counter() - started
    p = open_player(browser, page, tmp_path)
    load_ms = p.js("mocapView.loadMs")
    init_ms = p.js("mocapView.initMs")
    assert p.page.problems() == []
    assert p.js("mocapView.steps") == 10_000
    with capsys.disabled():
        print(f"\n10k frames x {motion.n_joints} joints: {len(page) / 1e6:.1f} MB HTML, "
              f"render_html {render_s:.2f} s, navigate-to-load {p.load_seconds:.3f} s, "
              f"page start to first frame {load_ms:.0f} ms (decode+draw {init_ms:.0f} ms)")
    assert p.load_seconds < LOAD_BOUND_S
    # the last frame is reachable and drawn
    p.page.key("End", key_code=35)
    p.next_frames()
    assert p.state()["frames"] == [9_999]


@pytest.mark.realdata
@pytest.mark.parametrize("relative", [
    "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",  # reference root at the origin
    "iclone-cmu-mocap/002_01.bvh",                           # 101 joints, RL_BoneRoot
    "lafan1-resolved/Geno_bind.bvh",                         # 2 frames
    "jaanga-cookbook/bvh-cmu-old/drunk1.bvh",                # inches, mixed orders
    "fairmotion/01_01.bvh",                                  # CMU units, 2752 frames
])
def test_real_files_open_clean_and_stand_on_the_floor(browser, tmp_path, real_data, relative):
    from conftest import real_file

    from mocapcli.io.bvh import read_bvh

    motion = read_bvh(str(real_file(real_data, relative)))
    p = open_player(browser, render_html([motion], contacts=detected([motion])), tmp_path)
    assert p.page.problems() == [] and p.page.requests() == [p.url]
    joints = p.js("mocapView.joints()")
    assert len(joints) >= 0.9 * motion.n_joints  # all but a hidden reference root
    assert p.colour_counts({"body": tints(PALETTE[0])})["body"] > MIN_SKELETON_PIXELS
    # upright: the top of the drawing is well above the hips (screen y grows down)
    top = min(j["y"] for j in joints)
    hips = next(j for j in joints if "hip" in j["name"].lower())
    assert top + 50 < hips["y"]


def test_clicking_the_contact_timeline_seeks(browser, tmp_path):
    motion = walk(100)
    planted = np.zeros(100, dtype=bool)
    planted[::3] = True
    p = open_player(browser, render_html([motion], contacts=[{"LeftFoot": planted}]), tmp_path)
    r = p.rect("strip")
    p.click(r["x"] + 0.5 * r["w"], r["y"] + r["h"] / 2)
    p.next_frames()
    assert 45 <= p.state()["frames"][0] <= 55


# ----------------------------------------------------------------------- cameras

#: Radians: the page keeps camera angles as float64 from the table's degrees and the
#: float32 hip positions; a wrong preset or facing is off by degrees.
ANGLE_TOL = 1e-4


def _press(p, key: str) -> None:
    p.page.key(key, code=f"Digit{key}" if key.isdigit() else f"Key{key.upper()}",
               key_code=ord(key.upper()), text=key)
    p.next_frames()


def test_camera_keys_apply_the_presets_from_the_characters_facing(browser, tmp_path):
    from mocapcli.viz.cameras import CAMERAS

    heading = 30.0  # the walker faces (and walks) 30 degrees from +Z
    p = open_player(browser, render_html([walk(60, heading_deg=heading)]), tmp_path,
                    fragment="frame=20")
    assert p.state()["preset"] is None
    help_rows = p.js("Array.from(document.querySelectorAll('#help-cameras tr'))"
                     ".map(r => r.textContent)")
    seen, distances = set(), {}
    for c in CAMERAS:
        _press(p, c.key)
        s = p.state()
        assert s["preset"] == c.name and s["frames"] == [19]
        yaw = np.radians(heading + c.yaw)
        turn = np.angle(np.exp(1j * (s["camera"]["yaw"] - yaw)))  # wrapped to (-pi, pi]
        assert turn == pytest.approx(0, abs=ANGLE_TOL)
        assert s["camera"]["pitch"] == pytest.approx(np.radians(c.pitch), abs=ANGLE_TOL)
        distances[c.name] = s["camera"]["dist"]
        seen.add(p.canvas_hash())
        assert any(row.startswith(c.key) and c.name in row for row in help_rows), help_rows
    assert len(seen) == len(CAMERAS)  # four different pictures
    # distances are in body heights: their ratios are the table's
    assert distances["feet"] / distances["front"] == pytest.approx(
        CAMERAS[3].distance / CAMERAS[0].distance)


def test_presets_show_the_body_from_where_they_say(browser, tmp_path):
    p = open_player(browser, render_html([walk(60)]), tmp_path, fragment="frame=1")

    def joints():
        return {j["name"]: j for j in p.js("mocapView.joints()")}

    _press(p, "1")  # front: the character's right hand is on the screen's left
    j = joints()
    assert j["RightHand"]["x"] + 40 < j["LeftHand"]["x"]
    _press(p, "2")  # side: its right side faces the camera
    j = joints()
    assert j["RightUpLeg"]["depth"] + 0.1 < j["LeftUpLeg"]["depth"]
    _press(p, "3")  # top, facing up the screen: toes above heels, left on the left
    j = joints()
    assert j["LeftToeBase_End"]["y"] + 10 < j["LeftFoot"]["y"]
    assert j["LeftUpLeg"]["x"] < j["RightUpLeg"]["x"]
    _press(p, "4")  # feet: low and close, the feet big and the head out of the picture
    j = joints()
    height = p.rect("view")["h"]
    assert j["Head_End"]["y"] < 0 < j["LeftFoot"]["y"] < height


def test_camera_from_the_page_data_the_fragment_and_r(browser, tmp_path):
    p = open_player(browser, render_html([walk(60)], camera="side"), tmp_path,
                    fragment="frame=5")
    assert p.state()["preset"] == "side"
    q = open_player(browser, render_html([walk(60)], camera="side"), tmp_path,
                    fragment="frame=5&camera=top", name="top.html")
    assert q.state()["preset"] == "top"
    _press(p, "1")
    assert p.state()["preset"] == "front"
    _press(p, "r")  # back to the camera the page opened with
    assert p.state()["preset"] == "side"


def test_fragment_frame_is_exact_when_rounded_rates_differ(browser, tmp_path):
    # Frame times as files round them (Bandai's 0.033333, CMU's 0.008333): frame 30
    # of the first clip starts a hair after the 116th step of the second's rate, and
    # rounding to the nearest step showed frame 29.
    clips = [walk(60, fps=1 / 0.033333), walk(240, fps=1 / 0.008333)]
    p = open_player(browser, render_html(clips), tmp_path, fragment="frame=30")
    assert p.state()["frames"][0] == 29
