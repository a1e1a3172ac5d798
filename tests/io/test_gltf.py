"""glTF 2.0 / GLB: round trips, the Khronos sample models, validity, Blender, bad input."""

from __future__ import annotations

import base64
import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.units import resolve_units
from mocapcli.errors import GltfError, MocapError
from mocapcli.io.bvh import read_bvh, write_bvh
from mocapcli.io.gltf import (
    animation_names,
    gltf_bytes,
    parse_gltf,
    read_gltf,
    write_gltf,
)
from mocapcli.ops.compare import default_position_tolerance, diff
from tests.conftest import real_file

#: ``diff --tol-deg`` of the round trip (the brief): float32 quaternions are good to
#: ~1e-5 degrees, so this leaves a factor of 10-100.
ROUND_TRIP_TOL_DEG = 0.001
#: Frames kept of each real clip: enough for a stride or two, fast to write and read.
CROP_FRAMES = 120
#: Node transforms of a re-written Khronos model: float32 storage of both files
#: (rotation components and translations, relative 6e-8, on values up to ~10).
FLOAT32_TOL = 1e-5
#: Blender's world positions against our FK, as a fraction of body height (the brief).
BLENDER_TOL_OF_HEIGHT = 1e-4
KHRONOS = "formats/gltf/khronos-sample-assets"
KHRONOS_MODELS = ("CesiumMan", "RiggedFigure", "RiggedSimple", "Fox")
REAL_CLIPS = {
    "cmu": "pybvh/cmu_12_01_walk.bvh",
    "bandai": "bandai-namco/dataset-2/dataset-2_run_normal_003.bvh",
    "lafan1": "lafan1-resolved/Geno_bind.bvh",
    "mixamo": "20tab-bvh-python/test_freebvh.bvh",
}


def _in_ci() -> bool:
    return bool(os.environ.get("CI"))


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("clip", sorted(REAL_CLIPS))
def test_bvh_gltf_bvh_round_trip(real_data, tmp_path, clip):
    source = real_file(real_data, REAL_CLIPS[clip])
    motion = read_bvh(str(source)).frames(slice(0, CROP_FRAMES))
    glb = tmp_path / "clip.glb"
    write_gltf(motion, str(glb))
    back = tmp_path / "back.bvh"
    write_bvh(read_gltf(str(glb)), str(back))
    again = read_bvh(str(back))
    result = diff(motion, again)
    assert result.within(ROUND_TRIP_TOL_DEG, default_position_tolerance(motion)), result.to_dict()
    assert again.skeleton.channels == motion.skeleton.channels
    assert np.array_equal(again.skeleton.end_sites, motion.skeleton.end_sites)
    assert again.frame_time == motion.frame_time


def test_embedded_gltf_reads_like_glb(real_data):
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS["cmu"]))).frames(slice(0, 30))
    a = parse_gltf(gltf_bytes(motion, binary=True))
    b = parse_gltf(gltf_bytes(motion, binary=False))
    assert np.array_equal(a.rotations, b.rotations)
    assert np.array_equal(a.translations, b.translations)


def test_written_file_is_metres_y_up(real_data):
    """A CMU clip (CMU units) written Z-up-declared or not comes out in metres in the
    file; read by a foreign reader (our reader without the extras) it is the motion in
    metres."""
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS["cmu"]))).frames(slice(0, 10))
    units = resolve_units(motion)
    data = gltf_bytes(motion)
    foreign = parse_gltf(_strip_extras(data))
    expected = world_positions(motion) * units.metres_per_unit
    assert units.up == "y"
    assert np.abs(world_positions(foreign) - expected).max() < FLOAT32_TOL


def test_z_up_motion_is_turned_y_up(real_data):
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS["bandai"]))).frames(slice(0, 10))
    to_z = quat.from_axis_angle([1.0, 0.0, 0.0], np.pi / 2)  # Y-up -> Z-up
    rot = np.array(motion.rotations)
    tr = np.array(motion.translations)
    rot[:, 0] = quat.mul(to_z, rot[:, 0])
    tr[:, 0] = quat.mul_vec(to_z, tr[:, 0])
    z_motion = motion.replace(rotations=rot, translations=tr)
    foreign = parse_gltf(_strip_extras(gltf_bytes(z_motion, units="cm", up="z")))
    assert np.abs(world_positions(foreign) - world_positions(motion) * 0.01).max() < FLOAT32_TOL
    back = parse_gltf(gltf_bytes(z_motion, units="cm", up="z"))
    assert diff(z_motion, back).within(ROUND_TRIP_TOL_DEG, default_position_tolerance(z_motion))


def _strip_extras(data: bytes) -> bytes:
    """The same GLB without mocapcli's extras: what any other writer would give."""
    doc, binary = _split_glb(data)
    doc.pop("extras", None)
    for node in doc["nodes"]:
        node.pop("extras", None)
    for anim in doc.get("animations", []):
        anim.pop("extras", None)
    return _join_glb(doc, binary)


def _split_glb(data: bytes) -> tuple[dict, bytes]:
    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + json_len])
    return doc, data[20 + json_len + 8:]


def _join_glb(doc: dict, binary: bytes) -> bytes:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(text), 0x4E4F534A)
            + text + struct.pack("<II", len(binary), 0x004E4942) + binary)


# --------------------------------------------------------------------------- Khronos models
def _khronos(real_data, name: str) -> bytes:
    return real_file(real_data, f"{KHRONOS}/{name}.glb").read_bytes()


@pytest.mark.parametrize("name", KHRONOS_MODELS)
def test_khronos_models_read_and_write_back(real_data, name):
    data = _khronos(real_data, name)
    anims = animation_names(data)
    assert anims
    for anim in anims:
        motion = parse_gltf(data, animation=anim.index)
        assert motion.n_frames >= 2 and motion.n_joints >= 2
        back = parse_gltf(gltf_bytes(motion, units="m", up="y"))
        assert back.skeleton.names == motion.skeleton.names
        assert np.array_equal(back.skeleton.parents, motion.skeleton.parents)
        assert back.n_frames == motion.n_frames and back.frame_time == motion.frame_time
        # Node transforms per frame: local rotation (sign-free) and translation.
        assert np.abs(quat.dot(back.rotations, motion.rotations)).min() > 1 - FLOAT32_TOL
        assert np.abs(back.translations - motion.translations).max() < FLOAT32_TOL


def test_khronos_keys_match_an_independent_decoder(real_data):
    """CesiumMan's rotation keys, decoded here from the bytes with plain struct/numpy,
    are the reader's rotations at the key frames (uniform keys are kept exactly)."""
    data = _khronos(real_data, "CesiumMan")
    doc, binary = _split_glb(data)
    motion = parse_gltf(data)
    checked = 0
    for ch in doc["animations"][0]["channels"]:
        if ch["target"]["path"] != "rotation":
            continue
        node_name = doc["nodes"][ch["target"]["node"]]["name"]
        if node_name == motion.skeleton.names[0]:
            continue  # the root carries the baked Z_UP and Armature nodes
        sampler = doc["animations"][0]["samplers"][ch["sampler"]]
        acc = doc["accessors"][sampler["output"]]
        view = doc["bufferViews"][acc["bufferView"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        xyzw = np.frombuffer(binary, "<f4", acc["count"] * 4, start).reshape(-1, 4)
        j = motion.skeleton.joint_index(node_name)
        ours = motion.rotations[:, j]
        assert len(ours) == len(xyzw)
        assert np.abs(np.abs(quat.dot(ours, xyzw[:, [3, 0, 1, 2]])) - 1).max() < FLOAT32_TOL
        checked += 1
    assert checked >= 10


def test_animation_by_name_and_index(real_data):
    data = _khronos(real_data, "Fox")
    assert [a.name for a in animation_names(data)] == ["Survey", "Walk", "Run"]
    walk = parse_gltf(data, animation="Walk")
    assert np.array_equal(walk.rotations, parse_gltf(data, animation=1).rotations)
    assert walk.n_frames != parse_gltf(data, animation="Run").n_frames
    with pytest.raises(GltfError, match="no animation named 'Jump'"):
        parse_gltf(data, animation="Jump")
    with pytest.raises(GltfError, match="animation 7 does not exist"):
        parse_gltf(data, animation=7)


# --------------------------------------------------------------------------- interpolation
def _one_joint_gltf(times, values, interpolation, path="rotation") -> bytes:
    """A .gltf with one skinned joint and one channel on it (data URI buffer)."""
    t = np.asarray(times, "<f4")
    v = np.asarray(values, "<f4")
    blob = t.tobytes() + v.tobytes()
    n = {"rotation": "VEC4", "translation": "VEC3"}[path]
    doc = {
        "asset": {"version": "2.0"},
        "nodes": [{"name": "root", "children": [1]}, {"name": "tip", "translation": [0, 1, 0]}],
        "skins": [{"joints": [0, 1]}],
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": t.nbytes},
                        {"buffer": 0, "byteOffset": t.nbytes, "byteLength": v.nbytes}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(t), "type": "SCALAR",
                       "min": [float(t.min())], "max": [float(t.max())]},
                      {"bufferView": 1, "componentType": 5126, "count": v.shape[0], "type": n}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": path}}],
                        "samplers": [{"input": 0, "output": 1, "interpolation": interpolation}]}],
    }
    return json.dumps(doc).encode()


def _z_turn(deg):
    q = quat.from_axis_angle([0.0, 0.0, 1.0], np.radians(deg))
    return q[..., [1, 2, 3, 0]]


def test_step_holds_and_linear_slerps():
    # Keys at 0 and 1 s on a 0.5 s grid with 0 and 90 degrees: frames at 0, 0.5, 1.
    keys = _z_turn(np.array([0.0, 90.0]))
    linear = parse_gltf(_one_joint_gltf([0.0, 0.5, 1.0], _z_turn(np.array([0.0, 45.0, 90.0])),
                                        "LINEAR"))
    assert linear.frame_time == 0.5
    angles = np.degrees(quat.angle(quat.identity(), linear.rotations[:, 0]))
    assert np.allclose(angles, [0, 45, 90], atol=1e-4)
    # Non-uniform keys (0, 0.3, 1 s) are resampled at 30 Hz.
    step = parse_gltf(_one_joint_gltf([0.0, 0.3, 1.0], np.stack([keys[0], keys[1], keys[0]]),
                                      "STEP"))
    assert step.frame_time == 1 / 30 and step.n_frames == 31
    angles = np.degrees(quat.angle(quat.identity(), step.rotations[:, 0]))
    held = (step.times >= 0.3 - 1e-6) & (step.times < 1.0 - 1e-6)
    assert np.allclose(angles[held], 90, atol=1e-4) and np.allclose(angles[~held], 0, atol=1e-4)


def test_cubicspline_is_hermite():
    # Translation x from 0 to 1 over 1 s, zero tangents: x(u) = 3u^2 - 2u^3.
    values = [[0, 0, 0], [0, 0, 0], [0, 0, 0],      # in-tangent, value, out-tangent
              [0, 0, 0], [1, 0, 0], [0, 0, 0]]
    motion = parse_gltf(_one_joint_gltf([0.0, 1.0], values, "CUBICSPLINE", "translation"), fps=4)
    # Two keys on a 1 s grid: kept as keys (2 frames); resampling is not needed.
    assert motion.n_frames == 2
    data = _one_joint_gltf([0.0, 0.25, 1.0], values[:3] + [[0, 0, 0], [0.15625, 0, 0],
                                                         [0, 0, 0]] + values[3:], "CUBICSPLINE",
                           "translation")
    motion = parse_gltf(data, fps=8)
    u = (motion.times[3:] - 0.25) / 0.75
    a = 0.15625
    expected = a + (1 - a) * (3 * u**2 - 2 * u**3)
    assert np.allclose(motion.translations[3:, 0, 0], expected, atol=1e-6)


# --------------------------------------------------------------------------- validity
def _structural_problems(data: bytes) -> list[str]:
    """Our own checks of the glTF rules a writer can break (spec 3.6, 3.7, 3.11)."""
    problems = []
    magic, version, total = struct.unpack_from("<III", data, 0)
    if (magic, version, total) != (0x46546C67, 2, len(data)):
        problems.append("GLB header")
    doc, binary = _split_glb(data)
    json_len = struct.unpack_from("<I", data, 12)[0]
    if json_len % 4 or len(binary) % 4 or doc["buffers"][0]["byteLength"] != len(binary):
        problems.append("chunk alignment or buffer length")
    for i, view in enumerate(doc["bufferViews"]):
        if view.get("byteOffset", 0) % 4 or view.get("byteOffset", 0) + view["byteLength"] \
                > len(binary):
            problems.append(f"bufferView {i}")
    size = {5121: 1, 5126: 4}
    comps = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
    for i, acc in enumerate(doc["accessors"]):
        view = doc["bufferViews"][acc["bufferView"]]
        if acc["count"] * comps[acc["type"]] * size[acc["componentType"]] > view["byteLength"]:
            problems.append(f"accessor {i} exceeds its view")
    skin = doc["skins"][0]
    if doc["accessors"][skin["inverseBindMatrices"]]["count"] != len(skin["joints"]):
        problems.append("inverseBindMatrices count")
    if not any(n.get("skin") == 0 and "mesh" in n for n in doc["nodes"]):
        problems.append("skin used by no mesh node")
    prim = doc["meshes"][0]["primitives"][0]
    if "min" not in doc["accessors"][prim["attributes"]["POSITION"]]:
        problems.append("POSITION without min/max")
    for anim in doc.get("animations", []):
        targets = [(c["target"]["node"], c["target"]["path"]) for c in anim["channels"]]
        if len(set(targets)) != len(targets):
            problems.append("two channels on one target")
        for s in anim["samplers"]:
            inp = doc["accessors"][s["input"]]
            if "min" not in inp or "max" not in inp:
                problems.append("sampler input without min/max")
    for node in doc["nodes"]:
        if "matrix" in node:
            problems.append("animated nodes must use TRS")
    return problems


def _validator_script() -> str | None:
    """How to run the Khronos validator with node, if it is installed (NODE_PATH)."""
    if shutil.which("node") is None:
        return None
    probe = subprocess.run(["node", "-e", "require.resolve('gltf-validator')"],
                           capture_output=True, check=False)
    return "ok" if probe.returncode == 0 else None


_VALIDATE_JS = """
const fs = require('fs');
require('gltf-validator').validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))
  .then((r) => console.log(JSON.stringify(r.issues)))
  .catch((e) => { console.error(String(e)); process.exit(3); });
"""


@pytest.mark.parametrize("clip", sorted(REAL_CLIPS))
def test_written_files_are_valid(real_data, tmp_path, clip):
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS[clip]))).frames(slice(0, 30))
    data = gltf_bytes(motion)
    assert _structural_problems(data) == []
    if _validator_script() is None:
        if _in_ci():
            pytest.fail("the Khronos glTF validator (npm gltf-validator) is not installed")
        pytest.skip("the Khronos glTF validator (npm gltf-validator) is not installed")
    for name, blob in (("clip.glb", data), ("clip.gltf", gltf_bytes(motion, binary=False))):
        path = tmp_path / name
        path.write_bytes(blob)
        run = subprocess.run(["node", "-e", _VALIDATE_JS, str(path)], capture_output=True,
                             text=True, check=True, timeout=120)
        issues = json.loads(run.stdout)
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


# --------------------------------------------------------------------------- Blender
_BLENDER_SCRIPT = """
import bpy, json, sys
glb, out, fps, fps_base, frames = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
# Blender frame f is at f * fps_base / fps seconds: the clip's frame times exactly.
bpy.context.scene.render.fps = int(fps)
bpy.context.scene.render.fps_base = float(fps_base)
# Debian's Blender 3.4 importer calls np.bool (gone from numpy 1.24) in its NORMALS
# shading guess; SMOOTH shading takes another path and does not touch the skeleton.
bpy.ops.import_scene.gltf(filepath=glb, import_shading="SMOOTH")
arm = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
heads = []
for f in range(int(frames)):
    bpy.context.scene.frame_set(f)
    heads.append([list(arm.matrix_world @ pb.head) for pb in arm.pose.bones])
json.dump({"bones": [pb.name for pb in arm.pose.bones], "heads": heads}, open(out, "w"))
"""


@pytest.mark.parametrize("clip", ["cmu", "mixamo"])
def test_blender_imports_our_glb(real_data, tmp_path, clip):
    if shutil.which("blender") is None:
        if _in_ci():
            pytest.fail("blender is not installed (apt-get install blender python3-numpy)")
        pytest.skip("blender is not installed")
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS[clip]))).frames(slice(0, 40))
    rate = round(motion.fps)
    units = resolve_units(motion)
    glb = tmp_path / "clip.glb"
    write_gltf(motion, str(glb))
    script, out = tmp_path / "oracle.py", tmp_path / "heads.json"
    script.write_text(_BLENDER_SCRIPT)
    subprocess.run(["blender", "-b", "--factory-startup", "--python", str(script), "--",
                    str(glb), str(out), str(rate), repr(rate * motion.frame_time),
                    str(motion.n_frames)],
                   capture_output=True, check=True, timeout=300)
    got = json.loads(out.read_text())
    heads = np.asarray(got["heads"])                     # Blender: Z up
    heads_y_up = np.stack([heads[..., 0], heads[..., 2], -heads[..., 1]], axis=-1)
    ours = world_positions(motion) * units.metres_per_unit
    idx = [motion.skeleton.joint_index(b) for b in got["bones"]]
    assert len(idx) == motion.n_joints
    height_m = units.height * units.metres_per_unit
    assert np.abs(heads_y_up - ours[:, idx]).max() <= BLENDER_TOL_OF_HEIGHT * height_m


# --------------------------------------------------------------------------- bad input
def _cmu_glb(real_data) -> bytes:
    motion = read_bvh(str(real_file(real_data, REAL_CLIPS["cmu"]))).frames(slice(0, 5))
    return gltf_bytes(motion)


def test_accessor_out_of_range_is_named_by_pointer(real_data):
    doc, binary = _split_glb(_cmu_glb(real_data))
    sampler = doc["animations"][0]["samplers"][0]
    doc["accessors"][sampler["output"]]["count"] += 1
    with pytest.raises(GltfError, match=rf"^x.glb: /accessors/{sampler['output']}: out of range"):
        parse_gltf(_join_glb(doc, binary), source="x.glb")
    doc["accessors"][sampler["output"]]["count"] -= 1
    sampler["input"] = 999
    with pytest.raises(GltfError, match=r"/animations/0/samplers/0/input: accessor 999 does not"):
        parse_gltf(_join_glb(doc, binary))


def test_truncated_glb_and_missing_buffer(real_data, tmp_path):
    data = _cmu_glb(real_data)
    with pytest.raises(GltfError, match="GLB: truncated: the header says"):
        parse_gltf(data[:-10], source="t.glb")
    cut = bytearray(data[:-10])
    cut[8:12] = struct.pack("<I", len(cut))
    with pytest.raises(GltfError, match="GLB: truncated chunk 1: it needs"):
        parse_gltf(bytes(cut))
    doc, binary = _split_glb(data)
    doc["buffers"][0]["uri"] = "gone.bin"
    path = tmp_path / "m.gltf"
    path.write_text(json.dumps(doc))
    with pytest.raises(GltfError, match=r"m.gltf: /buffers/0: missing buffer: 'gone.bin'"):
        read_gltf(str(path))
    with pytest.raises(MocapError, match="no skin"):
        parse_gltf(json.dumps({"asset": {"version": "2.0"}}).encode())
    with pytest.raises(GltfError, match="not glTF JSON"):
        parse_gltf(b"{not json")
    message = None
    try:
        parse_gltf(data[:-10], source="t.glb")
    except GltfError as exc:
        message = str(exc)
    assert message is not None and "\n" not in message


def test_joint_scale_is_refused():
    data = json.loads(_one_joint_gltf([0.0, 1.0], _z_turn(np.array([0.0, 90.0])), "LINEAR"))
    data["nodes"][1]["scale"] = [2.0, 2.0, 2.0]
    with pytest.raises(GltfError, match=r"/nodes/1: joint scale .* BVH skeletons have no scale"):
        parse_gltf(json.dumps(data).encode())


def test_external_buffer_and_normalized_rotations(tmp_path):
    """A .gltf whose buffer is a file beside it, with rotations stored as normalized
    int16 (allowed for rotation outputs, spec 3.11): read like float keys."""
    doc = json.loads(_one_joint_gltf([0.0, 0.5], _z_turn(np.array([0.0, 90.0])), "LINEAR"))
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    times, rot = blob[:8], np.frombuffer(blob[8:], "<f4").reshape(2, 4)
    shorts = np.round(rot * 32767).astype("<i2").tobytes()
    (tmp_path / "keys bin.bin").write_bytes(times + shorts)
    doc["buffers"] = [{"byteLength": len(times + shorts), "uri": "keys%20bin.bin"}]
    doc["bufferViews"][1]["byteLength"] = len(shorts)
    doc["accessors"][1].update(componentType=5122, normalized=True)
    path = tmp_path / "short.gltf"
    path.write_text(json.dumps(doc))
    motion = read_gltf(str(path))
    angles = np.degrees(quat.angle(quat.identity(), motion.rotations[:, 0]))
    # int16 steps of 1/32767 in a component: ~0.004 degrees.
    assert np.allclose(angles, [0.0, 90.0], atol=0.01)


def test_linear_resampling_turns_at_a_constant_rate():
    """Keys at 0, 0.3 and 1 s (not on one grid) resampled at 30 Hz: slerp's angle is
    linear in time between keys (nlerp's is not: 1.5 degrees off at a third of 90)."""
    keys = _z_turn(np.array([0.0, 90.0, 0.0]))
    motion = parse_gltf(_one_joint_gltf([0.0, 0.3, 1.0], keys, "LINEAR"))
    angles = np.degrees(quat.angle(quat.identity(), motion.rotations[:, 0]))
    t = motion.times
    expected = np.where(t <= 0.3, 90 * t / 0.3, 90 * (1 - (t - 0.3) / 0.7))
    # float32 key times (0.3 is 0.30000001) and float32 quaternions: ~1e-4 degrees.
    assert np.abs(angles - expected).max() < 1e-3
