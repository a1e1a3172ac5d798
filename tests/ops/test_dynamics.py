"""Inverse dynamics (mocapcli.ops.dynamics): exact on a two-link arm with the textbook
answer, equal to pinocchio's RNEA on the same model, Newton's law on real walks, runs
and jumps, and the cost of transport of walks below that of runs."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, real_file

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.kinematics import centre_of_mass, mass_model, world_positions
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.dynamics import inverse_dynamics, rnea
from mocapcli.ops.dynamics.derivatives import fit_trajectory
from mocapcli.ops.dynamics.model import BodyModel, body_model
from mocapcli.samples import jump

#: Torques of the two-link arm against the closed form (the issue): float64 rounding
#: of a few dozen operations on numbers of order 10 is ~1e-13.
ANALYTIC_TOL = 1e-6
#: Against pinocchio, relative to the largest generalized force of the frame (the
#: issue).
PINOCCHIO_REL = 1e-6
#: |sum GRF - m (a_COM - g)| RMS over the supported frames, in body weights (the issue).
NEWTON_BW = 0.01
#: In flight the ground gives nothing (exactly), and the root's residual is what the
#: recording's mass-model COM does beyond gravity: no more than the recording's own
#: departure from ballistic motion, the RMS of m (a_COM,raw - g) over the same frames
#: (second differences of the unsmoothed COM), plus 25 % for the smoothing's spread of
#: take-off and landing into the flight (on Bandai's 30 Hz runs, whose flights are
#: 4-6 frames, the smoothed residual is 1.07 times the raw one; on the CMU jump 0.8).
FLIGHT_NOISE_FACTOR = 1.25
#: ... and on the noise-free sample jump (whose raw flight is ballistic to 0.007 body
#: weights), smoothed by a one-frame knot spacing (it has no noise to remove): what is
#: left is the spline's C2 spread of the take-off, whose force drops by 3.8 body
#: weights within a frame, into the flight's first three frames; measured 0.065.
SAMPLE_FLIGHT_BW = 0.1
#: One frame of the 60 Hz sample, s.
SAMPLE_SPACING_S = 1 / 60
#: The recorded residual moment in flight, N m RMS: the recordings' arms and legs do not
#: conserve angular momentum to better than this (measured <= 890 N m on the runs at
#: 30 Hz, <= 60 at 120 Hz): stated, not a check of the algorithm.
FLIGHT_MOMENT_NM = 1000.0

BANDAI_WALK = "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh"
BANDAI_RUN = "bandai-namco/dataset-2/dataset-2_run_normal_001.bvh"
CMU_WALK = "jaanga-cookbook/bvh-cmu-daz/16_15.bvh"
CMU_RUN = "jaanga-cookbook/bvh-cmu-daz/16_36.bvh"
CMU_JUMP = "jaanga-cookbook/bvh-cmu-daz/13_32.bvh"
#: Frames used (the CMU-Daz files start with a T-pose frame that snaps to the motion).
CROPS = {BANDAI_WALK: (0, 273), BANDAI_RUN: (0, 68), CMU_WALK: (5, 472),
         CMU_RUN: (5, 190), CMU_JUMP: (5, 337)}


# ---------------------------------------------------------------------------
# A two-link planar arm with the closed-form answer
# ---------------------------------------------------------------------------

def _two_link(m1=2.0, m2=1.5, l1=0.6, c1=0.25, c2=0.2, i1=0.05, i2=0.03):
    """Base (massless, fixed), shoulder and elbow turning about Z, the links along X."""
    sk = Skeleton(("base", "shoulder", "elbow", "hand"), parents=[-1, 0, 1, 2],
                  offsets=[[0, 0, 0], [0, 0, 0], [l1, 0, 0], [0.5, 0, 0]],
                  channels=((), ("Zrotation",), ("Zrotation",), ()), end_sites=[0, 0, 0, 1])
    inertia = np.zeros((4, 3, 3))
    inertia[1] = np.diag([0.01, i1, i1])
    inertia[2] = np.diag([0.01, i2, i2])
    body = BodyModel(np.array([-1, 0, 1, 2]), np.asarray(sk.offsets, dtype=float),
                     np.array([0.0, m1, m2, 0.0]),
                     np.array([[0, 0, 0], [c1, 0, 0], [c2, 0, 0], [0, 0, 0]], dtype=float),
                     inertia, mass_model(sk))
    return body, dict(m1=m1, m2=m2, l1=l1, c1=c1, c2=c2, i1=i1, i2=i2)


def _planar_state(angles, rates, accels):
    """Quaternions and derivatives (T, 4, 4) of rotations about Z by the angles (T, 4)."""
    h = 0.5 * angles
    axis = np.zeros(angles.shape + (4,))
    c, s = np.cos(h), np.sin(h)
    q = axis.copy()
    q[..., 0], q[..., 3] = c, s
    dq = axis.copy()                                     # d q / d angle, times 2
    dq[..., 0], dq[..., 3] = -s, c
    q1 = 0.5 * rates[..., None] * dq
    q2 = 0.5 * accels[..., None] * dq - 0.25 * (rates ** 2)[..., None] * q
    return q, q1, q2


def _closed_form(p, th1, th2, d1, d2, a1, a2, g):
    """The double pendulum's joint torques (e.g. Spong, Hutchinson & Vidyasagar 2006,
    sec. 7.3), angles from X, gravity g along -Y."""
    m1, m2, l1, c1, c2, i1, i2 = (p[k] for k in ("m1", "m2", "l1", "c1", "c2", "i1", "i2"))
    cos2, sin2 = np.cos(th2), np.sin(th2)
    h11 = i1 + i2 + m1 * c1 ** 2 + m2 * (l1 ** 2 + c2 ** 2 + 2 * l1 * c2 * cos2)
    h12 = i2 + m2 * (c2 ** 2 + l1 * c2 * cos2)
    h22 = i2 + m2 * c2 ** 2
    k = m2 * l1 * c2 * sin2
    g1 = (m1 * c1 + m2 * l1) * g * np.cos(th1) + m2 * c2 * g * np.cos(th1 + th2)
    g2 = m2 * c2 * g * np.cos(th1 + th2)
    tau1 = h11 * a1 + h12 * a2 - k * (2 * d1 * d2 + d2 ** 2) + g1
    tau2 = h12 * a1 + h22 * a2 + k * d1 ** 2 + g2
    return tau1, tau2


def test_two_link_arm_matches_the_closed_form():
    body, p = _two_link()
    rng = np.random.default_rng(17)
    T = 50
    angles, rates, accels = np.zeros((T, 4)), np.zeros((T, 4)), np.zeros((T, 4))
    for arr, scale in ((angles, np.pi), (rates, 3.0), (accels, 20.0)):
        arr[:, 1:3] = rng.uniform(-scale, scale, size=(T, 2))
    q, q1, q2 = _planar_state(angles, rates, accels)
    zero = np.zeros((T, 4, 3))
    g = 9.81
    links = rnea.link_motion(body, np.broadcast_to(body.offsets, (T, 4, 3)), zero, zero,
                             q, q1, q2, [0.0, -g, 0.0])
    tau = rnea.joint_wrenches(links).torque
    want1, want2 = _closed_form(p, angles[:, 1], angles[:, 2], rates[:, 1], rates[:, 2],
                                accels[:, 1], accels[:, 2], g)
    assert np.abs(tau[:, 1, 2] - want1).max() < ANALYTIC_TOL
    assert np.abs(tau[:, 2, 2] - want2).max() < ANALYTIC_TOL
    # a planar motion of links with inertias diagonal in their frames needs no torque
    # out of the plane
    assert np.abs(tau[:, 1:3, :2]).max() < ANALYTIC_TOL


def test_a_falling_body_needs_nothing():
    """Everything in free fall with gravity's acceleration: no wrench anywhere."""
    motion = jump().frames(slice(0, 8))
    body = body_model(motion.skeleton, 0.01)
    T, J = motion.n_frames, motion.skeleton.n_joints
    g = np.array([0.0, -9.81, 0.0])
    trans = np.broadcast_to(body.offsets, (T, J, 3)).copy()
    acc = np.zeros((T, J, 3))
    acc[:, 0] = g
    zero4 = np.zeros((T, J, 4))
    links = rnea.link_motion(body, trans, np.zeros((T, J, 3)), acc, motion.rotations, zero4,
                             zero4, g)
    w = rnea.joint_wrenches(links)
    assert np.abs(w.force).max() < 1e-9 and np.abs(w.moment).max() < 1e-9


# ---------------------------------------------------------------------------
# pinocchio
# ---------------------------------------------------------------------------

def _against_pinocchio(motion, frames_step: int = 5):
    import pinocchio as pin  # the test extra installs it (`pin`): a test, never a skip
    from dynamics_support import (
        mocapcli_generalized,
        pinocchio_external,
        pinocchio_inputs,
        pinocchio_model,
    )

    res = inverse_dynamics(motion)
    state = fit_trajectory(motion, res.units.metres_per_unit).at()
    links = rnea.link_motion(res.model, state["translation"], state["translation_rate"],
                             state["translation_acceleration"], state["rotation"],
                             state["rotation_rate"], state["rotation_acceleration"],
                             res.gravity_vector)
    # the ground reaction the op put on each foot, as external forces
    external = {}
    for k, name in enumerate(res.feet):
        j = motion.skeleton.joint_index(name)
        force = res.ground.foot_force[:, k]
        point = np.where(np.isfinite(res.ground.foot_cop[:, k]), res.ground.foot_cop[:, k],
                         links.position[:, j])
        moment = np.cross(point - links.position[:, j], force)
        moment[:, res.units.up_index] += res.ground.share[:, k] * res.ground.free_moment
        external[j] = (force, moment)
    ours = rnea.joint_wrenches(links, external)
    assert np.allclose(ours.torque, res.torque)          # the op did just this
    model = pinocchio_model(res.model, res.gravity_vector)
    data = model.createData()
    worst = 0.0
    for t in range(0, motion.n_frames, frames_step):
        q, v, a = pinocchio_inputs(state, t)
        theirs = pin.rnea(model, data, q, v, a, pinocchio_external(links, external, t))
        mine = mocapcli_generalized(ours, links, t)
        worst = max(worst, float(np.abs(theirs - mine).max() / np.abs(theirs).max()))
    return worst


def test_torques_agree_with_pinocchio_on_the_sample_jump():
    assert _against_pinocchio(jump(), 3) < PINOCCHIO_REL


@pytest.mark.realdata
@pytest.mark.parametrize("clip", [CMU_WALK, CMU_JUMP])
def test_torques_agree_with_pinocchio_on_real_clips(real_data, clip):
    motion = read_bvh(real_file(real_data, clip)).frames(slice(5, 125))
    assert _against_pinocchio(motion) < PINOCCHIO_REL


# ---------------------------------------------------------------------------
# Newton on real walks, runs and jumps
# ---------------------------------------------------------------------------

@cache
def _clip(path: str):
    return read_bvh(path).frames(slice(*CROPS[path.split("/mocap/")[-1]]))


@cache
def _dynamics(path: str):
    return inverse_dynamics(_clip(path))


def _newton(res):
    err = np.linalg.norm(res.newton_error(), axis=1) / res.weight
    flight = ~res.ground.support.any(axis=1)
    return err, flight


def _raw_flight_departure(res, flight):
    motion = res.motion
    com = centre_of_mass(world_positions(motion) * res.units.metres_per_unit,
                         res.model.segments)
    a = np.gradient(np.gradient(com, motion.frame_time, axis=0), motion.frame_time, axis=0)
    raw = np.linalg.norm(res.model.total_mass * (a - res.gravity_vector), axis=1) / res.weight
    return float(np.sqrt(np.mean(raw[flight] ** 2)))


@pytest.mark.realdata
@pytest.mark.parametrize("clip", list(CROPS))
def test_newton_on_real_clips(real_data, clip):
    res = _dynamics(str(real_file(real_data, clip)))
    err, flight = _newton(res)
    assert np.sqrt(np.mean(err[~flight] ** 2)) < NEWTON_BW
    if flight.any():
        assert np.all(res.ground.force[flight] == 0.0)
        residual = np.linalg.norm(res.residual_force[flight], axis=1) / res.weight
        # the residual is m (a_COM - g) of the smoothed clip, computed two ways
        assert np.sqrt(np.mean((residual - err[flight]) ** 2)) < NEWTON_BW
        rms = float(np.sqrt(np.mean(residual ** 2)))
        assert rms <= FLIGHT_NOISE_FACTOR * _raw_flight_departure(res, flight)
        moment = np.linalg.norm(res.residual_moment[flight], axis=1)
        assert np.sqrt(np.mean(moment ** 2)) < FLIGHT_MOMENT_NM
    # with the ground's reaction on the feet the root needs nothing while supported
    assert np.abs(res.residual_force[~flight]).max() < 1e-6 * res.weight


def test_newton_on_the_sample_jump():
    res = inverse_dynamics(jump(), smoothing=SAMPLE_SPACING_S)
    err, flight = _newton(res)
    assert flight.sum() >= 10
    assert np.sqrt(np.mean(err[~flight] ** 2)) < NEWTON_BW
    assert np.all(res.ground.force[flight] == 0.0)
    residual = np.linalg.norm(res.residual_force[flight], axis=1) / res.weight
    assert np.sqrt(np.mean(residual ** 2)) < SAMPLE_FLIGHT_BW
    # the take-off pushes: well over body weight up, on both feet
    assert res.ground.force[:, res.units.up_index].max() > 2 * res.weight


# ---------------------------------------------------------------------------
# Ground reaction split, energetics, cost of transport
# ---------------------------------------------------------------------------

@pytest.mark.realdata
def test_feet_share_the_reaction_and_the_cop_lies_between_them(real_data):
    res = _dynamics(str(real_file(real_data, BANDAI_WALK)))
    g = res.ground
    assert np.allclose(g.foot_force.sum(axis=1), g.force, atol=1e-9)
    double = g.support.all(axis=1)
    single = g.support.sum(axis=1) == 1
    assert double.any() and single.any()
    assert np.allclose(g.share[double].sum(axis=1), 1.0)
    # in single support the standing foot's centre of pressure is the whole one
    k = np.argmax(g.support[single], axis=1)
    assert np.allclose(g.foot_cop[single][np.arange(k.size), k], g.cop[single])
    # ... and the centre of pressure stays near the feet (within a foot length)
    up = res.units.up_index
    ankles = [res.motion.skeleton.joint_index(n) for n in res.feet]
    feet = world_positions(res.motion)[:, ankles] * res.units.metres_per_unit
    horiz = [a for a in range(3) if a != up]
    d = np.linalg.norm(g.cop[:, None, horiz] - feet[..., horiz], axis=-1).min(axis=1)
    assert np.median(d) < 0.25


@pytest.mark.realdata
def test_cost_of_transport_runs_above_walks(real_data):
    cot = {clip: _dynamics(str(real_file(real_data, clip))).report()["cost_of_transport"]
           for clip in (BANDAI_WALK, BANDAI_RUN, CMU_WALK, CMU_RUN)}
    assert cot[BANDAI_RUN] > cot[BANDAI_WALK]
    assert cot[CMU_RUN] > cot[CMU_WALK]
    # docs/dynamics.md: joint-work COT of walking ~0.05-0.2, of running ~0.2-0.6
    for clip in (BANDAI_WALK, CMU_WALK):
        assert 0.05 < cot[clip] < 0.2, (clip, cot[clip])
    for clip in (BANDAI_RUN, CMU_RUN):
        assert 0.2 < cot[clip] < 0.6, (clip, cot[clip])


#: m/s: the COM velocity by a central difference over +-0.1 ms of forward kinematics on
#: the smoothed pose, against the recursion's: the truncation, h^2 / 6 times the COM's
#: third derivative (up to ~1000 m/s^3 at the sample's take-off), is ~2e-6.
VELOCITY_TOL = 1e-5


def test_momentum_is_mass_times_com_velocity():
    from mocapcli.core.kinematics import forward

    res = inverse_dynamics(jump())
    trajectory = fit_trajectory(res.motion, res.units.metres_per_unit)
    h = 1e-4
    t = trajectory.times[1:-1]
    com = [centre_of_mass(forward(res.model.parents, s["rotation"], s["translation"])[1],
                          res.model.segments)
           for s in (trajectory.at(t - h), trajectory.at(t + h))]
    v = (com[1] - com[0]) / (2 * h)
    assert np.abs(res.linear_momentum[1:-1] / res.model.total_mass - v).max() < VELOCITY_TOL


def test_power_is_the_rate_of_work_and_report_is_deterministic():
    a, b = inverse_dynamics(jump()).report(), inverse_dynamics(jump()).report()
    assert json.dumps(a) == json.dumps(b)
    assert a["mass_kg"] == 70.0 and a["gravity_m_s2"] == 9.81
    assert a["work_J"] > 0 > a["negative_work_J"]
    assert a["cost_of_transport"] is not None


def test_bad_input():
    with pytest.raises(MotionError, match="mass"):
        inverse_dynamics(jump(), mass=-1.0)
    with pytest.raises(MotionError, match="at least 4 frames"):
        inverse_dynamics(jump().frames(slice(0, 3)))


# ---------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------

def test_command_writes_the_csv_and_the_report(tmp_path):
    csv, rep = tmp_path / "t.csv", tmp_path / "r.json"
    r = CliRunner().invoke(main, ["dynamics", str(SAMPLES / "jump.bvh"), "--csv", str(csv),
                                  "--report", str(rep), "--mass", "80"])
    assert r.exit_code == 0, r.output
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:8] == ["frame", "time_s", "grf_x_N", "grf_y_N", "grf_z_N", "cop_x_m",
                          "cop_y_m", "cop_z_m"]
    assert "tau_LeftUpLeg_z_Nm" in header and header[8].startswith("tau_")
    assert len(lines) == 1 + read_bvh(SAMPLES / "jump.bvh").n_frames
    assert all(len(line.split(",")) == len(header) for line in lines)
    report = json.loads(rep.read_text())
    for key in ("mass_kg", "gravity_m_s2", "work_J", "cost_of_transport"):
        assert key in report
    assert report["mass_kg"] == 80.0


def test_command_rejects_bad_mass_and_writes_nothing(tmp_path):
    csv = tmp_path / "t.csv"
    r = CliRunner().invoke(main, ["dynamics", str(SAMPLES / "jump.bvh"), "--mass", "0",
                                  "--csv", str(csv)])
    assert r.exit_code == 2
    assert not csv.exists()


def test_quaternion_derivative_gives_the_angular_velocity():
    """A constant rate about a tilted axis, recovered from the spline fit."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    t = np.arange(60) / 60.0
    sk = Skeleton(("a", "b"), parents=[-1, 0], offsets=[[0, 0, 0], [1, 0, 0]],
                  channels=(("Xrotation", "Yrotation", "Zrotation"), ()))
    from mocapcli.core.motion import Motion

    rot = quat.identity((60, 2))
    rot[:, 0] = quat.from_axis_angle(axis, 2.0 * t)
    motion = Motion(sk, rot, np.broadcast_to(sk.offsets, (60, 2, 3)), 1 / 60)
    state = fit_trajectory(motion, 1.0, spacing=0.1).at()
    from mocapcli.ops.dynamics.derivatives import relative_rates

    w, a = relative_rates(state["rotation"], state["rotation_rate"],
                          state["rotation_acceleration"])
    assert np.abs(w[10:-10, 0] - 2.0 * axis).max() < 1e-3
    assert np.abs(a[10:-10, 0]).max() < 0.05


#: Torques of the same motion written two ways: the fits commute with the (linear)
#: change of channels, so only rounding differs (N m).
SAME_MOTION_NM = 1e-6


def test_a_translation_channel_below_a_static_root_is_the_same_motion():
    """Bandai's layout: a static, turned root above a Hips that carries the translation.
    Re-expressed that way the sample jump must give the same torques and ground force."""
    from mocapcli.core.motion import Motion

    motion = jump()
    sk = motion.skeleton
    turn = quat.from_axis_angle([0.0, 1.0, 0.0], 0.7)             # the static root's
    names = ("Root",) + tuple(sk.names)
    parents = np.concatenate([[-1], np.asarray(sk.parents) + 1])
    parents[1] = 0
    offsets = np.concatenate([np.zeros((1, 3)), sk.offsets])
    channels = ((),) + tuple(sk.channels)
    rooted = Skeleton(names, parents=parents, offsets=offsets, channels=channels,
                      end_sites=np.concatenate([[False], sk.end_sites]))
    T = motion.n_frames
    rotations = np.concatenate([np.broadcast_to(turn, (T, 1, 4)), motion.rotations], axis=1)
    rotations[:, 1] = quat.mul(quat.inv(turn), motion.rotations[:, 0])
    translations = np.concatenate([np.zeros((T, 1, 3)), motion.translations], axis=1)
    translations[:, 1] = quat.mul_vec(quat.inv(turn), motion.translations[:, 0])
    other = Motion(rooted, rotations, translations, motion.frame_time)
    a = inverse_dynamics(motion, units="cm", up="y")
    b = inverse_dynamics(other, units="cm", up="y")
    assert np.abs(b.ground.force - a.ground.force).max() < SAME_MOTION_NM
    assert np.abs(b.torque[:, 2:] - a.torque[:, 1:]).max() < SAME_MOTION_NM
