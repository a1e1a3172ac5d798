"""Tests for the ``fourier-style`` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from fourier_support import TIRED, gait

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.io.bvh import read_bvh, write_bvh
from mocapcli.ops import fourier


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fourier")
    walk = gait(5.0, 30.0, period=1.1, phase0=0.2)
    tired = gait(6.0, 30.0, phase0=0.7, **TIRED)
    fast = gait(4.0, 30.0, period=0.9, stride=150.0)
    sk = tired.skeleton
    other = Motion(sk.with_names(tuple("Pelvis" if n == "Hips" else n for n in sk.names)),
                   tired.rotations, tired.translations, tired.frame_time)
    paths = {}
    for name, m in (("walk", walk), ("tired", tired), ("fast", fast), ("other", other)):
        paths[name] = str(d / f"{name}.bvh")
        write_bvh(m, paths[name], precision=9)
    return paths


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_blend_writes_a_motion_and_reports(files, tmp_path):
    out = tmp_path / "half.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "-s", "0.5")
    assert r.exit_code == 0, r.output
    m = read_bvh(str(out))
    assert m.n_frames == read_bvh(files["walk"]).n_frames
    assert "A: " in r.stderr and "B: " in r.stderr and "aligned to A by correlation" in r.stderr
    assert "output: interpolate s = 0.5, period 1.21 s" in r.stderr
    assert r.stdout == ""


def test_json_report(files, tmp_path):
    out = tmp_path / "x.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "-s", "1.5", "--json",
            "--duration", "10", "--harmonics", "6")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["s"] == 1.5 and rep["mode"] == "interpolate" and rep["harmonics"] == 6
    assert rep["frames"] == 301 and read_bvh(str(out)).n_frames == 301
    pa, pb = rep["motions"]["A"]["period_s"], rep["motions"]["B"]["period_s"]
    assert pa == pytest.approx(1.1, abs=0.01) and pb == pytest.approx(1.32, abs=0.01)
    assert rep["period_s"] == pytest.approx(pa + 1.5 * (pb - pa))
    assert rep["motions"]["B"]["phase_shift_cycles"] != 0


def test_output_matches_the_library_call_and_is_deterministic(files, tmp_path):
    o1, o2 = tmp_path / "a.bvh", tmp_path / "b.bvh"
    for o in (o1, o2):
        assert run("fourier-style", files["walk"], files["tired"], "-o", o, "-s", "0.3",
                   "--precision", "9").exit_code == 0
    assert o1.read_bytes() == o2.read_bytes()
    lib = fourier.style(read_bvh(files["walk"]), read_bvh(files["tired"]), 0.3).motion
    assert quat.angle(read_bvh(str(o1)).rotations, lib.rotations).max() < 1e-7


def test_transfer_period_cycles_and_align_options(files, tmp_path):
    out = tmp_path / "t.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "--transfer", files["fast"], "-o", out,
            "-s", "1", "--period-a", "1.1", "--cycles", "2", "--align", "LeftUpLeg", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["mode"] == "transfer" and set(rep["motions"]) == {"A", "B", "C"}
    assert rep["motions"]["A"]["detection"]["source"] == "given"
    assert rep["motions"]["A"]["period_s"] == 1.1
    assert rep["motions"]["B"]["cycle"]["cycles"] == 2
    assert read_bvh(str(out)).n_frames == read_bvh(files["fast"]).n_frames


def test_analyze_text_and_json(files):
    r = run("fourier-style", "--analyze", files["walk"], "--harmonics", "4")
    assert r.exit_code == 0, r.output
    assert "period:     1.1 s" in r.stdout and "LeftLeg" in r.stdout
    assert "4 of" in r.stdout and "h4" in r.stdout and "h5" not in r.stdout
    r = run("fourier-style", "--analyze", files["walk"], "--json")
    rep = json.loads(r.stdout)
    assert rep["period_s"] == pytest.approx(1.1, abs=0.005)
    joints = {j["joint"]: j for j in rep["joints"]}
    assert len(joints["LeftUpLeg"]["harmonic_energy_deg2"]) == 8
    assert sum(joints["LeftUpLeg"]["energy_fraction"]) == pytest.approx(1.0)
    assert rep["residual"]["rotation_rms_deg"] > 0


@pytest.mark.parametrize("args, message", [
    (["{walk}"], "missing motion B"),
    (["{walk}", "{tired}"], "missing -o/--output"),
    (["--analyze", "{walk}", "{tired}"], "--analyze takes one motion"),
    (["{walk}", "{tired}", "-o", "-", "--json"], "both want stdout"),
])
def test_usage_errors(files, args, message):
    r = run("fourier-style", *[a.format(**files) for a in args])
    assert r.exit_code == 2
    assert message in r.output


@pytest.mark.parametrize("extra, message", [
    ([], "skeletons of A and B differ: only in A: Hips; only in B: Pelvis"),
    (["--period", "soon"], "period of the motions must be 'auto' or seconds, got 'soon'"),
    (["--cycles", "9"], "9 cycles requested"),
    (["--align", "Tail"], "unknown joint 'Tail'"),
])
def test_bad_input_is_one_line_and_writes_nothing(files, tmp_path, extra, message):
    out = tmp_path / "never.bvh"
    b = files["other"] if not extra else files["tired"]
    r = run("fourier-style", files["walk"], b, "-o", out, *extra)
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and message in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.output
    assert not out.exists()


def test_help_has_an_example():
    r = run("fourier-style", "--help")
    assert r.exit_code == 0 and "Example:" in r.output and "--transfer" in r.output


def test_stdout_output(files):
    r = run("fourier-style", files["walk"], files["tired"], "-o", "-", "--duration", "1")
    assert r.exit_code == 0
    assert r.stdout.startswith("HIERARCHY") and "Frames: 31" in r.stdout
    assert np.isfinite(float(r.stdout.strip().split()[-1]))


def test_negative_weights_and_ramps_parse(files, tmp_path):
    out = tmp_path / "neg.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "-s", "-0.5",
            "--s-end", "-1", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["s"] == -0.5 and rep["s_end"] == -1.0
    pa, pb = rep["motions"]["A"]["period_s"], rep["motions"]["B"]["period_s"]
    assert rep["period_end_s"] == pytest.approx(pa - (pb - pa))


def test_loop_option(files, tmp_path):
    out = tmp_path / "loop.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "--loop", "--duration",
            "0", "--json")
    assert r.exit_code == 0, r.output
    lp = json.loads(r.stdout)["loop"]
    assert lp["cycles"] == 1 and read_bvh(str(out)).n_frames == lp["frames_per_cycle"]
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "--loop", "--s-end", "1")
    assert r.exit_code == 2 and "a looping output has one style" in r.stderr


def test_plant_feet_option_reports_the_slide(files, tmp_path):
    out = tmp_path / "p.bvh"
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "--plant-feet")
    assert r.exit_code == 0, r.output
    assert "stance feet slide" in r.stderr and "before planting" in r.stderr
    # Planted by default.
    r = run("fourier-style", files["walk"], files["tired"], "-o", out)
    assert r.exit_code == 0 and "before planting" in r.stderr
    from mocapcli.ops.registry import operation
    assert operation("fourier-style").param("plant_feet").default is True
    r = run("fourier-style", files["walk"], files["tired"], "-o", out, "--no-plant-feet")
    assert "feet not planted: --no-plant-feet" in r.stderr
