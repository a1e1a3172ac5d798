"""render_html without a browser: self-containment, data layout, units, errors."""

from __future__ import annotations

import base64
import hashlib
import json
import re

import numpy as np
import pytest
from vizkit import humanoid, walk

from mocapcli.cli.view import foot_contacts
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.viz.html import default_labels, display_positions, render_html

#: float32 keeps ~7 significant digits; positions are a few metres.
F32_TOL_M = 1e-6


def payload(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="mocap-data">(.*?)</script>', page, re.S)
    assert m, "no data block"
    return json.loads(m.group(1))


def decoded_positions(entry: dict) -> np.ndarray:
    raw = base64.b64decode(entry["positions"])
    return np.frombuffer(raw, dtype="<f4").reshape(entry["frames"], len(entry["names"]), 3)


def detected(motion: Motion) -> dict[str, np.ndarray]:
    """The contacts ``view --contacts`` detects and passes in."""
    return foot_contacts(motion, resolve_units(motion))


def test_same_input_same_bytes():
    a, b = walk(60), walk(45, fps=24)
    assert render_html([a, b], ["a", "b"], contacts=[detected(a), detected(b)]) == \
        render_html([a, b], ["a", "b"], contacts=[detected(a), detected(b)])


def test_page_references_nothing_outside_itself():
    page = render_html([walk(30)])
    # Every src/href is a data: URL, and no URL scheme that could reach a network.
    for attr in re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', page):
        assert attr.startswith("data:"), attr
    assert not re.search(r"https?://|//cdn|wss?://", page)
    assert "import(" not in page and "fetch(" not in page and "XMLHttpRequest" not in page


def test_content_security_policy_pins_the_inline_script_and_style():
    page = render_html([walk(30)])
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', page).group(1)
    csp = csp.replace("&#x27;", "'")
    assert "default-src 'none'" in csp
    script = re.search(r"<script>(.*)</script>", page, re.S).group(1)
    style = re.search(r"<style>(.*)</style>", page, re.S).group(1)
    for text, directive in ((script, "script-src"), (style, "style-src")):
        digest = base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()
        assert f"{directive} 'sha256-{digest}'" in csp


def test_positions_round_trip_in_metres():
    motion = walk(50)
    data = payload(render_html([motion], ["w"]))
    got = decoded_positions(data["motions"][0])
    want = world_positions(motion) * 0.01  # the walker is in centimetres
    np.testing.assert_allclose(got, want, atol=F32_TOL_M)
    entry = data["motions"][0]
    assert entry["names"] == list(motion.skeleton.names)
    assert entry["frameTime"] == motion.frame_time
    assert entry["units"] == "cm, Y up"


def test_z_up_clip_is_turned_upright_by_a_proper_rotation():
    y_up, z_up = walk(40), walk(40, up="z")
    uz = resolve_units(z_up)
    assert uz.up == "z"
    got = display_positions(z_up, uz)
    want = display_positions(y_up, resolve_units(y_up))
    np.testing.assert_allclose(got, want, atol=1e-9)
    # and the page carries the upright version
    data = payload(render_html([z_up]))
    np.testing.assert_allclose(decoded_positions(data["motions"][0]), want, atol=F32_TOL_M)
    assert data["motions"][0]["units"] == "cm, Z up"


def test_given_units_override_the_guess():
    data = payload(render_html([walk(20)], units="m"))
    got = decoded_positions(data["motions"][0])
    np.testing.assert_allclose(got, world_positions(walk(20)), rtol=1e-6)


def test_labels_cannot_break_out_of_the_page():
    evil = "</script><script>alert(1)</script><!--"
    page = render_html([walk(10)], [evil], title=evil)
    assert evil not in page
    assert payload(page)["motions"][0]["label"] == evil
    assert page.count("</script>") == 2  # the data block and the player


def test_overlay_entries_get_distinct_colours_and_layout():
    data = payload(render_html([walk(10), walk(12), walk(14)], layout="side"))
    colours = [m["color"] for m in data["motions"]]
    assert len(set(colours)) == 3
    assert data["layout"] == "side"


def test_hidden_reference_root_and_followed_joint():
    # A rig whose root only carries the body (Bandai's joint_Root) hides that root.
    sk = humanoid()
    names = ("Reference",) + sk.names
    parents = np.concatenate([[-1], sk.parents + 1])
    parents[1] = 0
    offsets = np.vstack([[0, 0, 0], sk.offsets])
    channels = (("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                 "Yrotation"),) + sk.channels
    from mocapcli.core.skeleton import Skeleton

    rig = Skeleton(names, parents, offsets, channels, np.concatenate([[False], sk.end_sites]))
    w = walk(20)
    rot = np.concatenate([np.tile([1.0, 0, 0, 0], (20, 1, 1)), w.rotations], axis=1)
    tr = np.concatenate([np.zeros((20, 1, 3)), w.translations], axis=1)
    entry = payload(render_html([Motion(rig, rot, tr, w.frame_time)]))["motions"][0]
    assert entry["hidden"] == [0]
    assert entry["centre"] == 1
    plain = payload(render_html([w]))["motions"][0]
    assert plain["hidden"] == [] and plain["centre"] == 0


def test_given_contacts_become_frame_runs():
    motion = walk(10)
    mask = np.array([1, 1, 0, 0, 1, 1, 1, 0, 0, 1], dtype=bool)
    data = payload(render_html([motion], contacts=[{"LeftFoot": mask}]))
    (c,) = data["motions"][0]["contacts"]
    assert c["joint"] == motion.skeleton.joint_index("LeftFoot")
    assert c["runs"] == [[0, 2], [4, 7], [9, 10]]
    assert data["showContacts"] is True


def test_contacts_off_embeds_none():
    data = payload(render_html([walk(10)]))
    assert data["motions"][0]["contacts"] == [] and data["showContacts"] is False


def test_contacts_given_as_none_or_empty_show_the_timeline_without_runs():
    data = payload(render_html([walk(10), walk(10)], contacts=[None, {}]))
    assert data["showContacts"] is True
    assert [m["contacts"] for m in data["motions"]] == [[], []]


def test_errors_name_the_problem():
    with pytest.raises(MotionError, match="at least one motion"):
        render_html([])
    with pytest.raises(MotionError, match="unknown layout"):
        render_html([walk(5)], layout="grid")
    with pytest.raises(MotionError, match="2 labels for 1 motions"):
        render_html([walk(5)], ["a", "b"])
    with pytest.raises(MotionError, match="has 3 frames, the motion has 5"):
        render_html([walk(5)], contacts=[{"LeftFoot": [True, False, True]}])
    with pytest.raises(MotionError, match="unknown joint 'Nose'"):
        render_html([walk(5)], contacts=[{"Nose": np.ones(5, bool)}])
    with pytest.raises(MotionError, match="2 contact sets for 1 motions"):
        render_html([walk(5)], contacts=[None, None])
    empty = walk(5).frames(slice(0, 0))
    with pytest.raises(MotionError, match="no frames"):
        render_html([empty])


def test_default_labels_are_file_stems_unless_they_clash():
    assert default_labels(["a/walk.bvh", "b/run.BVH"]) == ["walk", "run"]
    assert default_labels(["a/walk.bvh", "b/walk.bvh"]) == ["a/walk.bvh", "b/walk.bvh"]


def test_ten_thousand_frames_embed_compactly():
    motion = walk(10_000)
    page = render_html([motion])
    coords = motion.n_frames * motion.n_joints * 3
    # float32 in base64 is 16/3 bytes per coordinate; the rest of the page is small.
    assert len(page) < coords * 16 / 3 + 200_000



# ----------------------------------------------------------------------- cameras

def test_the_camera_presets_are_in_the_page_data():
    from mocapcli.viz.cameras import CAMERA_NAMES, camera_table

    data = payload(render_html([walk(30)]))
    assert data["cameras"] == camera_table()
    assert [c["name"] for c in data["cameras"]] == list(CAMERA_NAMES)
    assert set(CAMERA_NAMES) == {"front", "side", "top", "feet"}
    keys = [c["key"] for c in data["cameras"]]
    assert len(set(keys)) == len(keys) and all(len(k) == 1 for k in keys)
    assert data["camera"] is None
    assert payload(render_html([walk(30)], camera="feet"))["camera"] == "feet"


def test_the_presets_are_defined_only_in_the_table():
    # The page's script and template take names and keys from the data: a preset named
    # in them would be a second definition that can drift from the table.
    from importlib import resources

    from mocapcli.viz.cameras import CAMERA_NAMES

    for name in ("player.js", "player.html"):
        text = resources.files("mocapcli.viz").joinpath(name).read_text(encoding="utf-8")
        for preset in CAMERA_NAMES:
            if preset != "side":  # also a layout name
                assert f'"{preset}"' not in text and f"'{preset}'" not in text, (name, preset)


def test_unknown_camera_is_refused():
    with pytest.raises(MotionError, match="unknown camera 'back': use front, side, top, feet"):
        render_html([walk(10)], camera="back")


def test_facing_pair_is_the_hips():
    from mocapcli.viz.html import facing_pair

    sk = humanoid()
    assert facing_pair(sk) == [sk.joint_index("LeftUpLeg"), sk.joint_index("RightUpLeg")]
    assert payload(render_html([walk(10)]))["motions"][0]["facing"] == facing_pair(sk)
