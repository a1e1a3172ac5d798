"""``check``'s ``joint_limits`` against an ASF's own per-DOF limits, on CMU 02_01.

The independent computation reads the numbers straight from the files' text: each
bone's ``dof`` and ``limits`` from the ASF, each frame's values from the AMC (the
values the limits bound), and takes the largest excess. The measure gets the motion's
quaternions and must find those angles again (:mod:`mocapcli.core.limits`). A
violation of known size is planted in the AMC text on known frames.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, real_file

from mocapcli.cli import main
from mocapcli.errors import MotionError
from mocapcli.io import acclaim
from mocapcli.ops.check import check

ASF = "formats/asf-amc/motioncapturepy/02.asf"
AMC = "formats/asf-amc/motioncapturepy/02_01.amc"
#: The issue's bar: the reported size within 5 % of the planted one.
SIZE_TOL = 0.05
#: The joint_limits threshold of every profile (deg).
THRESHOLD = 10.0
#: Planted: the left knee bent 14 degrees past its most (170) on AMC frames 101-120, the
#: right hip extended 12 degrees past its least (rx -160) on frames 201-215.
PLANTS = (("ltibia", 0, "most", 14.0, range(101, 121)),
          ("rfemur", 0, "least", 12.0, range(201, 216)))
LEGS = ("lfemur", "ltibia", "lfoot", "ltoes", "rfemur", "rtibia", "rfoot", "rtoes")


def text_limits(asf_text: str) -> dict[str, list[tuple[str, float, float]]]:
    """``{bone: [(dof, least, most), ...]}`` (degrees) read from the ASF's text."""
    out = {}
    bonedata = asf_text.split(":bonedata")[1].split(":hierarchy")[0]
    for block in re.findall(r"^\s*begin\s*$(.*?)^\s*end\s*$", bonedata, re.S | re.M):
        name = re.search(r"name\s+(\S+)", block).group(1)
        dof = re.search(r"dof\s+([^\n]+)", block)
        if dof is None:
            continue
        pairs = re.findall(r"\(\s*(\S+)\s+(\S+)\s*\)", block)
        out[name] = [(d, float(lo), float(hi)) for d, (lo, hi) in zip(dof.group(1).split(),
                                                                      pairs)]
    return out


def text_frames(amc_text: str) -> list[dict[str, list[float]]]:
    frames: list[dict[str, list[float]]] = []
    for line in amc_text.splitlines():
        words = line.split()
        if not words or words[0].startswith((":", "#")):
            continue
        if len(words) == 1 and words[0].isdigit():
            frames.append({})
        else:
            frames[-1][words[0]] = [float(w) for w in words[1:]]
    return frames


def excess_per_frame(frames, limits, joints) -> np.ndarray:
    """(T,) largest excess (deg) over the bones in ``joints``."""
    out = np.zeros(len(frames))
    for t, f in enumerate(frames):
        for bone in joints:
            for v, (_, lo, hi) in zip(f[bone], limits[bone]):
                out[t] = max(out[t], v - hi, lo - v)
    return out


def planted_amc(amc_text: str, limits) -> str:
    """The AMC text with :data:`PLANTS` written into it."""
    lines = amc_text.splitlines()
    frame = 0
    for i, line in enumerate(lines):
        words = line.split()
        if len(words) == 1 and words[0].isdigit():
            frame = int(words[0])
            continue
        for bone, k, side, size, frames in PLANTS:
            if words and words[0] == bone and frame in frames:
                _, lo, hi = limits[bone][k]
                words[1 + k] = repr(hi + size if side == "most" else lo - size)
                lines[i] = " ".join(words)
    return "\n".join(lines) + "\n"


def ranges(mask: np.ndarray) -> list[list[int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1)
    return [[int(a), int(b)] for a, b in zip(np.r_[idx[0], idx[cuts + 1]],
                                              np.r_[idx[cuts], idx[-1]])]


@pytest.fixture(scope="module")
def cmu(real_data):
    asf_path, amc_path = real_file(real_data, ASF), real_file(real_data, AMC)
    asf_text = asf_path.read_text()
    return asf_path, asf_text, amc_path.read_text(), text_limits(asf_text)


def test_a_planted_violation_is_found_with_its_size_and_frames(cmu, tmp_path):
    asf_path, _, amc_text, limits = cmu
    amc = tmp_path / "02_01.amc"
    amc.write_text(planted_amc(amc_text, limits))
    motion, asf = acclaim.read_acclaim(str(asf_path), str(amc))
    legs = tuple(lim for lim in asf.limits if lim.joint in LEGS)
    m = check(motion, limits=legs, fail=False).report()["measures"]["joint_limits"]
    expected = excess_per_frame(text_frames(amc.read_text()), limits, LEGS)
    assert expected.max() == pytest.approx(14.0)          # the planted knee, no more
    assert m["value"] == pytest.approx(expected.max(), rel=SIZE_TOL)
    assert m["frames"] == ranges(expected > THRESHOLD)
    assert m["frames"] == [[100, 119], [200, 214]]        # 0-based: AMC frames 101-120...
    assert m["where"].startswith("ltibia rx 184.0 deg (limits -10 to 170)")
    assert not m["passed"]


def test_the_real_clip_against_its_own_limits(cmu, real_data):
    """02_01 is not within its own limits: its wrists turn up to 29.7 degrees past
    them (lwrist ry 29.7 beyond its 0), its legs stay within 4.3. The measure agrees
    with the AMC's own numbers on every DOF."""
    asf_path, _, amc_text, limits = cmu
    motion, asf = acclaim.read_acclaim(str(asf_path), str(real_file(real_data, AMC)))
    m = check(motion, limits=asf.limits, fail=False).report()["measures"]["joint_limits"]
    frames = text_frames(amc_text)
    expected = excess_per_frame(frames, limits, list(limits))
    assert m["value"] == pytest.approx(expected.max(), abs=1e-6)
    assert m["value"] == pytest.approx(29.69, abs=0.01)
    assert m["where"].startswith("lwrist ry")
    assert m["frames"] == ranges(expected > THRESHOLD)
    legs = excess_per_frame(frames, limits, LEGS).max()
    assert 4.0 < legs < THRESHOLD
    for key, (low, high) in m["detail"]["angle_range_deg"].items():
        dof, bone = key.split(":")
        k = [d for d, _, _ in limits[bone]].index(dof)
        values = [f[bone][k] for f in frames]
        assert (low, high) == pytest.approx((min(values), max(values)), abs=1e-6)


def test_limits_of_joints_the_clip_lacks_are_refused(cmu):
    from mocapcli.io.bvh import read_bvh

    asf_path = cmu[0]
    with pytest.raises(MotionError, match="does not have: lfemur, ltibia"):
        check(read_bvh(SAMPLES / "walk.bvh"), limits=acclaim.read_limits(str(asf_path)),
              fail=False)


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_the_command_reads_limits_and_defaults_to_the_clips_own(cmu, real_data, tmp_path):
    asf_path = cmu[0]
    amc = real_file(real_data, AMC)
    r = _run("check", amc, "--json")                      # its own 02.asf, found beside it
    assert r.exit_code == 1, r.output
    m = json.loads(r.stdout)["measures"]["joint_limits"]
    assert m["where"].startswith("lwrist ry")
    assert m["detail"]["ranges_deg"]["rx:ltibia"] == [-10.0, 170.0, "skeleton limits (ASF)"]
    r = _run("check", amc, "--limits", "human", "--json")
    assert "knee_flexion" in json.loads(r.stdout)["measures"]["joint_limits"]["detail"][
        "ranges_deg"], r.output
    r = _run("check", amc, "--limits", asf_path, "--max", "joint_limits=30", "--json")
    assert json.loads(r.stdout)["measures"]["joint_limits"]["passed"], r.output
    # Bad input: one line, exit 2.
    r = _run("check", SAMPLES / "walk.bvh", "--limits", asf_path)
    assert r.exit_code == 2
    assert r.output.count("\n") == 1
    assert f"{asf_path}: limits name joints the motion does not have: lfemur, ltibia" in \
        r.output and "walk.bvh" in r.output
    r = _run("check", amc, "--limits", SAMPLES / "walk.bvh")
    assert r.exit_code == 2
    assert r.output.count("\n") == 1 and "not an ASF file" in r.output
    plain = tmp_path / "plain.asf"
    r = _run("convert", SAMPLES / "walk.bvh", "-o", plain)
    assert r.exit_code == 0, r.output
    r = _run("check", SAMPLES / "walk.bvh", "--limits", plain)
    assert r.exit_code == 2 and "states no limits" in r.output


def test_a_pipeline_step_reads_an_asf_beside_its_spec(cmu, real_data, tmp_path):
    asf_text = cmu[1]
    (tmp_path / "02.asf").write_text(asf_text)
    spec = {"version": 1, "inputs": {"clip": str(real_file(real_data, AMC))},
            "steps": [{"id": "qa", "op": "check",
                       "with": {"limits": "02.asf", "max": {"joint_limits": 30}}}],
            "outputs": {"qa": "qa.json"}}
    (tmp_path / "spec.yaml").write_text(json.dumps(spec))
    r = _run("run", tmp_path / "spec.yaml", "-C", tmp_path / "out")
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "out" / "qa.json").read_text())
    m = report["measures"]["joint_limits"]
    assert m["value"] == pytest.approx(29.69, abs=0.01)
    spec["steps"][0]["with"]["limits"] = "spec.yaml"
    (tmp_path / "bad.yaml").write_text(json.dumps(spec))
    r = _run("run", tmp_path / "bad.yaml", "-C", tmp_path / "out2")
    assert r.exit_code == 2 and "not an ASF file" in r.output
    assert r.output.count("\n") == 1
