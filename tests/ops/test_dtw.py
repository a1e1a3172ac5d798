"""Dynamic time warping: the DP, features, alignment, search (mocapcli.ops.dtw)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file
from dtaidistance import dtw_ndim
from dtw_helpers import sine_warp, time_warped, turned, walk

from mocapcli.core import quat
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import dtw as D
from mocapcli.ops.dtw import core

#: Round-off of ||a||^2 + ||b||^2 - 2ab on centred features of O(1 m) size, summed over
#: a few hundred cells: far below any real frame distance (~1e-3 m^2).
ZERO_COST = 1e-12
#: Relative agreement of two DTW implementations summing the same squares in another
#: order (and our prefix-sum scan on long horizontal runs).
REL = 1e-9
#: Yaw/translation invariance: features are rotated back exactly up to float round-off.
INVARIANCE = 1e-9
#: Warp recovery: the issue's criterion, one frame at every frame.
ONE_FRAME = 1.0

BANDAI = "bandai-namco/dataset-2/dataset-2_walk_normal_{:03d}.bvh"
DAZ = "jaanga-cookbook/bvh-cmu-daz/16_{}.bvh"
CC3 = "iclone-cmu-mocap/002_0{}.bvh"


@pytest.fixture(scope="module")
def clips(real_data):
    load = lambda rel: read_bvh(str(real_file(real_data, rel)))  # noqa: E731
    return {
        "bandai1": load(BANDAI.format(1)), "bandai2": load(BANDAI.format(2)),
        "bandai3": load(BANDAI.format(3)),
        "daz15": load(DAZ.format(15)), "daz31": load(DAZ.format(31)),
        "cc1": load(CC3.format(1)), "cc2": load(CC3.format(2)),
    }


# ------------------------------------------------------------------ a reference DP
def naive_dtw(d, weight=1, max_slope=None, subsequence=False, lo=None, hi=None):
    """Cell-by-cell DP over (last step, run length) states: the definition itself."""
    n, m = d.shape
    best: dict = {}
    for i in range(n):
        for j in range(m):
            if lo is not None and not lo[i] <= j <= hi[i]:
                continue
            cand: dict = {}
            if i == 0 and (j == 0 or subsequence):
                cand[("d", 0)] = weight * d[i, j]
            for pi, pj, kind, w in ((i - 1, j - 1, "d", weight), (i - 1, j, "v", 1),
                                    (i, j - 1, "h", 1)):
                for (last, run), c in best.get((pi, pj), {}).items():
                    if kind == "d":
                        key = ("d", 0)
                    else:
                        r = run + 1 if last == kind else 1
                        if max_slope is not None and r > max_slope:
                            continue
                        key = (kind, r)
                    cand[key] = min(cand.get(key, np.inf), c + w * d[i, j])
            best[(i, j)] = cand
    ends = [(n - 1, j) for j in range(m)] if subsequence else [(n - 1, m - 1)]
    return min((min(best[e].values(), default=np.inf) for e in ends if e in best),
               default=np.inf)


def naive_pattern_dtw(d, weight, runs, diagonals, subsequence=False, lo=None, hi=None):
    """Cell-by-cell DP of Sakoe and Chiba's slope constraint: at most ``runs`` horizontal
    or vertical steps in a row, then at least ``diagonals`` diagonal steps. States are
    (last step, run length or diagonals since the last run, capped)."""
    n, m = d.shape
    best: dict = {}
    for i in range(n):
        for j in range(m):
            if lo is not None and not lo[i] <= j <= hi[i]:
                continue
            cand: dict = {}
            if i == 0 and (j == 0 or subsequence):
                cand[("d", diagonals)] = weight * d[i, j]
            for pi, pj, kind, w in ((i - 1, j - 1, "d", weight), (i - 1, j, "v", 1),
                                    (i, j - 1, "h", 1)):
                for (last, count), c in best.get((pi, pj), {}).items():
                    if kind == "d":
                        key = ("d", min(count + 1, diagonals) if last == "d" else
                               min(1, diagonals))
                    elif last == "d" and count == diagonals:
                        key = (kind, 1)
                    elif last == kind and count < runs:
                        key = (kind, count + 1)
                    else:
                        continue
                    cand[key] = min(cand.get(key, np.inf), c + w * d[i, j])
            best[(i, j)] = cand
    ends = [(n - 1, j) for j in range(m)] if subsequence else [(n - 1, m - 1)]
    return min((min(best[e].values(), default=np.inf) for e in ends if e in best),
               default=np.inf)


def pattern_holds(path, runs, diagonals):
    """The path keeps the constraint: runs of at most ``runs`` steps, each followed by at
    least ``diagonals`` diagonal steps (except at the end)."""
    steps = [tuple(s) for s in np.diff(path, axis=0).tolist()]
    run = diag = 0
    last = None
    for k, step in enumerate(steps):
        if step == (1, 1):
            diag += 1
            run = 0
            last = step
            continue
        if last == step:
            run += 1
        elif last is None or (last == (1, 1) and (diag >= diagonals or run == 0 and k == diag)):
            run = 1
        else:
            return False
        if run > runs:
            return False
        diag = 0
        last = step
    return True


def path_cost(d, path, weight):
    steps = np.diff(path, axis=0)
    w = np.where(np.all(steps == 1, axis=1), weight, 1)
    return weight * d[path[0, 0], path[0, 1]] + np.sum(w * d[path[1:, 0], path[1:, 1]])


def assert_monotone(path, n, m, *, subsequence=False):
    steps = np.diff(path, axis=0)
    ok = {(0, 1), (1, 0), (1, 1)}
    assert {tuple(s) for s in steps.tolist()} <= ok
    assert path[0, 0] == 0 and path[-1, 0] == n - 1
    if not subsequence:
        assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (n - 1, m - 1)


@pytest.mark.parametrize("seed", range(6))
def test_dp_equals_cell_by_cell_definition(seed):
    rng = np.random.default_rng(seed)
    for trial in range(24):
        n, m = rng.integers(2, 13, size=2)
        x, y = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        cost = core.SquaredEuclidean(x, y)
        d = cost.block(0, n, 0, m)
        pattern = ("symmetric1", "symmetric2")[trial % 2]
        weight = 1 + trial % 2
        slope = (None, 1, 2, 3)[trial % 4]
        sub = trial % 3 == 0
        band = None if sub or trial % 5 < 2 else 0.25
        lo, hi = core.band_limits(n, m, band, max_slope=slope) if band else (None, None)
        expected = naive_dtw(d, weight, slope, sub, lo, hi)
        if not np.isfinite(expected):
            with pytest.raises(MotionError):
                core.dtw(cost, step_pattern=pattern, max_slope=slope, subsequence=sub, band=band)
            continue
        res = core.dtw(cost, step_pattern=pattern, max_slope=slope, subsequence=sub, band=band)
        assert res.total == pytest.approx(expected, rel=REL)
        assert path_cost(d, res.path, weight) == pytest.approx(res.total, rel=REL)
        assert_monotone(res.path, n, m, subsequence=sub)
        if slope is not None:
            assert max(core.path_runs(res.path)) <= slope
        if band is not None:
            i, j = res.path.T
            assert np.all((lo[i] <= j) & (j <= hi[i]))


@pytest.mark.parametrize("seed", range(4))
def test_slope_pattern_dp_equals_cell_by_cell_definition(seed):
    rng = np.random.default_rng(100 + seed)
    for trial in range(24):
        n, m = rng.integers(2, 14, size=2)
        x, y = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        cost = core.SquaredEuclidean(x, y)
        d = cost.block(0, n, 0, m)
        pattern = ("symmetric1", "symmetric2")[trial % 2]
        weight = 1 + trial % 2
        runs, diagonals = ((1, 2), (1, 3), (2, 3), (3, 2), (2, 2))[trial % 5]
        sub = trial % 3 == 0
        band = None if sub or trial % 4 < 2 else 0.3
        lo, hi = core.band_limits(n, m, band, max_slope=runs) if band else (None, None)
        expected = naive_pattern_dtw(d, weight, runs, diagonals, sub, lo, hi)
        kw = dict(step_pattern=pattern, max_slope=runs, min_diagonals=diagonals,
                  subsequence=sub, band=band)
        if not np.isfinite(expected):
            with pytest.raises(MotionError):
                core.dtw(cost, **kw)
            continue
        res = core.dtw(cost, **kw)
        assert res.total == pytest.approx(expected, rel=REL)
        assert path_cost(d, res.path, weight) == pytest.approx(res.total, rel=REL)
        assert_monotone(res.path, n, m, subsequence=sub)
        assert pattern_holds(res.path, runs, diagonals), res.path.tolist()
        if band is not None:
            i, j = res.path.T
            assert np.all((lo[i] <= j) & (j <= hi[i]))


def test_pattern_fits_is_the_steepest_path():
    # With one run step and two diagonals: H D D H D D ... reaches 1 + 3 k columns.
    for n in range(2, 12):
        for m in range(2, 30):
            d = np.zeros((n, m))
            possible = np.isfinite(naive_pattern_dtw(d + 1.0, 1, 1, 2))
            assert core.pattern_fits(n, m, 1, 2) == possible, (n, m)


def test_long_horizontal_runs_use_the_exact_scan(monkeypatch):
    # Rows needing more relaxation passes than allowed fall back to the prefix-sum scan.
    rng = np.random.default_rng(7)
    x, y = rng.normal(size=(5, 2)), rng.normal(size=(40, 2))
    cost = core.SquaredEuclidean(x, y)
    expected = naive_dtw(cost.block(0, 5, 0, 40), 2)
    monkeypatch.setattr(core, "_RELAX_PASSES", 0)
    assert core.dtw(cost).total == pytest.approx(expected, rel=REL)


def test_bound_prunes_without_changing_the_result():
    rng = np.random.default_rng(3)
    for sub in (False, True):
        x, y = rng.normal(size=(20, 3)), rng.normal(size=(31, 3))
        cost = core.SquaredEuclidean(x, y)
        full = core.dtw(cost, subsequence=sub, bound=np.inf)
        tight = core.dtw(cost, subsequence=sub, bound=full.total * (1 + 1e-9))
        assert tight.total == pytest.approx(full.total, rel=REL)
        assert np.array_equal(tight.path, full.path)
        assert core.dtw(cost, subsequence=sub, bound=0.99 * full.total).total == np.inf


def test_band_limits_are_slanted_symmetric_and_connected():
    lo, hi = core.band_limits(100, 250, 0.1)
    centre = np.arange(100) * 249 / 99
    assert np.all(lo <= np.ceil(centre)) and np.all(hi >= np.floor(centre))
    assert np.all(hi - lo <= 2 * 25 + 1)
    assert np.all(lo[1:] <= hi[:-1] + 1)              # consecutive rows overlap
    assert lo[0] == 0 and hi[-1] == 249
    cells = {(i, j) for i in range(100) for j in range(lo[i], hi[i] + 1)}
    lo_t, hi_t = core.band_limits(250, 100, 0.1)
    swapped = {(j, i) for i in range(250) for j in range(lo_t[i], hi_t[i] + 1)}
    assert cells == swapped


def test_banded_dp_computes_only_the_band():
    # Memory and work are O(n * band): count the cost-matrix cells requested.
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(1500, 4)), rng.normal(size=(1650, 4))
    base = core.SquaredEuclidean(x, y)
    requested = []

    class Counting:
        n, m = base.n, base.m

        def block(self, i0, i1, j0, j1):
            requested.append((i1 - i0) * (j1 - j0))
            return base.block(i0, i1, j0, j1)

    res = core.dtw(Counting(), band=0.02, path=True)
    lo, hi = core.band_limits(1500, 1650, 0.02)
    band_cells = int(np.sum(hi - lo + 1))
    assert band_cells < 1500 * 1650 / 8
    assert sum(requested) <= 3 * band_cells
    assert max(requested) <= core._BLOCK_CELLS * 3
    assert res.total >= core.dtw(base, path=False).total * (1 - REL)   # banded >= free


def test_distance_equals_dtaidistance_on_real_features(clips):
    fa, fb = D.feature_pair(clips["bandai1"], clips["bandai2"])
    x, y = fa.stacked(0.01), fb.stacked(0.01)       # pose and velocity features
    # dtaidistance returns sqrt(sum of squared distances along the path), symmetric1.
    ours = D.dtw_distance(x, y, step_pattern="symmetric1")
    assert ours == pytest.approx(dtw_ndim.distance_fast(x, y) ** 2, rel=REL)
    # Equal lengths: our slanted band of radius r is dtaidistance's window r + 1
    # (it allows |i - j| < window; for unequal lengths its window is not slanted).
    n = min(len(x), len(y))
    r = int(0.05 * n)
    banded = D.dtw_distance(x[:n], y[:n], step_pattern="symmetric1", band=r / n)
    assert banded == pytest.approx(dtw_ndim.distance_fast(x[:n], y[:n], window=r + 1) ** 2,
                                   rel=REL)


# ---------------------------------------------------------------- DTW properties
@pytest.mark.parametrize("features", ["positions", "rotations"])
def test_self_alignment_is_the_diagonal_with_zero_cost(clips, features):
    for name in ("bandai1", "daz15", "cc1"):
        a = clips[name]
        res = D.align(a, a, features=features)
        n = a.n_frames
        assert np.array_equal(res.path, np.stack([np.arange(n)] * 2, axis=1))
        assert abs(res.cost) < ZERO_COST
        np.testing.assert_allclose(res.warp, np.arange(n), atol=1e-9)
        assert np.max(quat.angle(res.motion.rotations, a.rotations)) < 1e-9


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
@pytest.mark.parametrize("band", [None, 0.1])
def test_symmetric_patterns_are_symmetric(clips, pattern, band):
    for a, b in (("bandai1", "bandai2"), ("daz15", "daz31"), ("cc1", "cc2")):
        fa, fb = D.feature_pair(clips[a], clips[b])
        x, y = fa.stacked(0.01), fb.stacked(0.01)
        ab = core.dtw(core.SquaredEuclidean(x, y), step_pattern=pattern, band=band)
        ba = core.dtw(core.SquaredEuclidean(y, x), step_pattern=pattern, band=band)
        assert ab.total == pytest.approx(ba.total, rel=REL)
        assert_monotone(ab.path, len(x), len(y))
        assert_monotone(ba.path, len(y), len(x))


@pytest.mark.parametrize("features", ["positions", "rotations"])
def test_planted_time_warp_is_recovered_within_one_frame(clips, features):
    for name, out_frames in (("bandai1", 300), ("daz15", 400), ("cc1", 200)):
        a = clips[name]
        tau = sine_warp(a.n_frames, out_frames)
        warped = time_warped(a, tau)           # warped(j) = a(tau(j))
        # The planted warp plays parts of the clip up to 2.2x as fast: beyond the default
        # slope limit (1.5x), so the limit is lifted to recover it.
        res = D.align(a, warped, features=features, max_slope=0)
        truth = np.interp(np.arange(a.n_frames), tau, np.arange(out_frames))
        assert np.max(np.abs(res.warp - truth)) <= ONE_FRAME, name
        assert res.motion.n_frames == a.n_frames
        assert res.motion.frame_time == a.frame_time
        assert np.all(np.diff(res.warp) > 0)   # no frozen frames


def test_clips_at_other_frame_rates_align_in_time(clips):
    # A 120 fps clip onto its own 30 fps version: reference frame i is source frame 4i.
    from mocapcli.ops.timing import resample

    source = clips["daz15"]
    ref = resample(source, 30.0)
    res = D.align(ref, source)
    assert res.motion.n_frames == ref.n_frames and res.motion.frame_time == ref.frame_time
    truth = np.arange(ref.n_frames) * ref.frame_time / source.frame_time
    # Each reference frame matches a run of 4 source frames; the first run is cut off
    # by the clip's start (frames 0-2, centre 1), so the ends may miss by a frame and a
    # bit; inside, the run centres are within half a source frame.
    assert np.max(np.abs(res.warp - truth)) <= 1.5
    assert np.max(np.abs(res.warp - truth)[10:-10]) <= 0.75


def test_aligned_output_has_no_stutter(clips):
    for a, b in (("bandai1", "bandai3"), ("daz15", "daz31"), ("cc1", "cc2")):
        res = D.align(clips[a], clips[b])
        steps = np.diff(res.warp)
        assert np.all(steps > 0)                      # no frozen frames
        assert res.warp[0] >= 0 and res.warp[-1] <= clips[b].n_frames - 1
        # Stutter is a jerky speed: the raw path's per-frame advance jumps between 0
        # and 2; the warp curve's speed changes at least five times less (RMS).
        rows = res.path[:, 0]
        centre = np.array([res.path[rows == i, 1].mean() for i in range(clips[a].n_frames)])
        raw_jerk = np.sqrt(np.mean(np.diff(centre, 2) ** 2))
        assert np.sqrt(np.mean(np.diff(res.warp, 2) ** 2)) < raw_jerk / 5


@pytest.mark.parametrize("features", ["positions", "rotations"])
def test_turning_and_moving_a_clip_changes_nothing(clips, features):
    for a, b, shift in (("bandai1", "bandai2", (250.0, -80.0)), ("daz15", "daz31", (-40., 300.))):
        fa, fb = D.feature_pair(clips[a], clips[b], features=features)
        moved = turned(clips[b], 2.1, shift)
        fa2, fm = D.feature_pair(clips[a], moved, features=features)
        d0 = core.SquaredEuclidean(fa.stacked(0.01), fb.stacked(0.01)).block(
            0, fa.n_frames, 0, fb.n_frames)
        d1 = core.SquaredEuclidean(fa2.stacked(0.01), fm.stacked(0.01)).block(
            0, fa.n_frames, 0, fb.n_frames)
        assert np.max(np.abs(d1 - d0)) < INVARIANCE
        if features == "rotations":
            g0 = D.cost_provider(fa, fb, rotation_metric="geodesic").block(0, 50, 0, 60)
            g1 = D.cost_provider(fa2, fm, rotation_metric="geodesic").block(0, 50, 0, 60)
            assert np.max(np.abs(g1 - g0)) < INVARIANCE


def test_geodesic_metric_is_weighted_squared_angle(clips):
    fa, fb = D.feature_pair(clips["bandai1"], clips["bandai2"], features="rotations")
    geo = D.cost_provider(fa, fb, alpha=0.0, rotation_metric="geodesic")
    chord = D.cost_provider(fa, fb, alpha=0.0, rotation_metric="chordal")
    i, j = np.array([0, 10, 100, 200]), np.array([5, 10, 90, 260])
    angles = quat.angle(fa.quaternions[i], fb.quaternions[j])          # (4, K)
    np.testing.assert_allclose(geo.cells(i, j), angles ** 2 @ fa.weights, rtol=1e-12)
    np.testing.assert_allclose(chord.cells(i, j), 4 * np.sin(angles / 2) ** 2 @ fa.weights,
                               rtol=1e-9)
    blk = geo.block(0, 40, 0, 50)
    assert np.all(chord.block(0, 40, 0, 50) <= blk + 1e-12)           # chordal <= geodesic


def test_lee_weights_and_key_joints_found_by_structure(clips):
    names = lambda sk, idx: {sk.names[j] for j in idx}  # noqa: E731
    sk = clips["bandai1"].skeleton
    assert names(sk, D.lee_weights(sk)) == {
        "Hips", "Spine", "Chest", "UpperLeg_L", "LowerLeg_L", "UpperLeg_R", "LowerLeg_R",
        "UpperArm_L", "LowerArm_L", "UpperArm_R", "LowerArm_R"}
    sk = clips["daz15"].skeleton
    assert {"hip", "abdomen", "chest", "lThigh", "rShin", "lShldr", "rForeArm"} <= \
        names(sk, D.lee_weights(sk))
    roles = D.joint_roles(clips["cc1"].skeleton)
    cc = clips["cc1"].skeleton.names
    assert cc[roles["pelvis"]] == "CC_Base_Hip" and cc[roles["left_knee"]] == "CC_Base_L_Calf"
    assert len(D.key_joints(clips["cc1"].skeleton)) == 17


def test_different_skeletons_align_by_roles_and_by_map(clips):
    # Two performers on two rigs (CMU subject 16 on Daz, subject 2 on CC3): by roles.
    res = D.align(clips["daz15"], clips["cc1"])
    assert np.isfinite(res.cost) and np.all(np.diff(res.warp) > 0)
    assert res.details["motion_joints"][0] == "CC_Base_Hip"
    # A renamed copy with an explicit map gives exactly the original alignment.
    a, b = clips["bandai1"], clips["bandai2"]
    renamed = b.replace(skeleton=b.skeleton.with_names(tuple("x_" + n for n in b.skeleton.names)))
    mapping = {n: "x_" + n for n in a.skeleton.names}
    direct = D.align(a, b, features="rotations")
    mapped = D.align(a, renamed, features="rotations", joint_map=mapping)
    assert mapped.cost == pytest.approx(direct.cost, rel=1e-12)
    assert np.array_equal(mapped.path, direct.path)
    with pytest.raises(MotionError, match="no counterpart"):
        D.align(a, renamed.replace(skeleton=renamed.skeleton.with_names(
            tuple(f"j{k}" for k in range(renamed.n_joints)))))


def test_slope_constraint_limits_runs(clips):
    a, b = clips["bandai1"], clips["bandai3"]
    free = D.align(a, b, max_slope=0)
    limited = D.align(a, b, max_slope=2)
    assert max(core.path_runs(limited.path)) <= 2 < max(core.path_runs(free.path))
    assert limited.total_cost >= free.total_cost * (1 - REL)
    with pytest.raises(MotionError, match="cannot be aligned"):
        D.align(a, a.frames(slice(0, 60)), max_slope=2)
    with pytest.raises(MotionError, match="at least 1.25"):
        D.align(a, b, max_slope=1)         # a limit of 1 allows no warping at all


def test_lower_bounds_never_exceed_dtw(clips):
    fa, fb = D.feature_pair(clips["daz15"], clips["daz31"])
    x, y = fa.stacked(0.01), fb.stacked(0.01)
    for band in (None, 0.05, 0.2):
        for pattern in ("symmetric1", "symmetric2"):
            exact = core.dtw(core.SquaredEuclidean(x, y), step_pattern=pattern, band=band).total
            lb = core.lb_keogh(x, y, band=band)
            assert 0 < lb <= exact * (1 + REL)
    exact = core.dtw(core.SquaredEuclidean(x[100:200], y), subsequence=True).total
    assert 0 < core.lb_keogh(x[100:200], y, subsequence=True) <= exact * (1 + REL)


# ------------------------------------------------------------------------ search
def test_planted_warped_subclip_is_found_at_its_offset(clips):
    long = clips["daz15"]
    start, stop = 170, 330
    tau = start + sine_warp(stop - start, 190, amount=0.05)
    query = time_warped(long, tau)
    db = {"bandai": clips["bandai2"], "daz31": clips["daz31"], "daz15": long}
    res = D.search(query, db, subsequence=True, top=3)
    best = res.matches[0]
    assert best.name == "daz15"
    assert abs(best.start - start) <= 1 and abs(best.end - (stop - 1)) <= 1


@pytest.fixture(scope="module")
def bandai_folder(real_data):
    folder = real_data / "bandai-namco" / "dataset-2"
    db = [(p.name, read_bvh(str(p))) for p in sorted(folder.glob("*.bvh"))]
    assert len(db) >= 18
    return [(name, m) for name, m in db if "walk_normal_001" not in name]


@pytest.mark.parametrize("subsequence, pattern", [(False, "symmetric1"), (False, "symmetric2"),
                                                  (True, "symmetric2")])
def test_pruned_search_equals_brute_force(bandai_folder, clips, subsequence, pattern):
    db = bandai_folder
    query = clips["bandai1"].frames(slice(40, 160)) if subsequence else clips["bandai1"]
    kw = dict(subsequence=subsequence, top=4, per_clip=2 if subsequence else 1,
              step_pattern=pattern)
    pruned = D.search(query, db, **kw)
    brute = D.search(query, db, prune=False, **kw)
    key = lambda r: [(m.name, m.start, m.end) for m in r.matches]  # noqa: E731
    assert key(pruned) == key(brute)
    np.testing.assert_allclose([m.cost for m in pruned.matches],
                               [m.cost for m in brute.matches], rtol=REL)
    assert brute.dtw_runs == len(db) and brute.pruned == 0
    assert pruned.pruned + pruned.abandoned > 0          # pruning did something
    if not subsequence:
        assert {m.name for m in pruned.matches[:2]} == {"dataset-2_walk_normal_002.bvh",
                                                        "dataset-2_walk_normal_003.bvh"}


def test_search_ranks_a_turned_copy_first():
    query = walk(150, seed=1)
    db = {"other": walk(160, seed=2, cycle_s=0.8), "turned": turned(walk(150, seed=1), 1.0,
                                                                     (300, 40)),
          "slow": walk(170, seed=3, cycle_s=1.6)}
    res = D.search(query, db, top=3)
    assert res.matches[0].name == "turned" and res.matches[0].cost < ZERO_COST
    assert [m.rank for m in res.matches] == [1, 2, 3]


def test_user_errors_are_motion_errors():
    a = walk(40)
    with pytest.raises(MotionError, match="at least 2 frames"):
        D.align(a, a.frames(slice(0, 1)))
    with pytest.raises(MotionError, match="unknown joint"):
        D.align(a, a, joints=["Nope"])
    with pytest.raises(MotionError, match="step pattern"):
        D.align(a, a, step_pattern="asymmetric")
    with pytest.raises(MotionError, match="band"):
        D.search(a, [a], subsequence=True, band=0.1)
    with pytest.raises(MotionError, match="alpha"):
        D.align(a, a, alpha=-1)


def test_pipeline_steps_match_the_library_functions():
    import inspect

    from mocapcli.pipeline.steps import get_step

    for op, function, motion_param, produces in (("dtw-align", D.align, "motion", "motion"),
                                                 ("dtw-search", D.search, "query", "report")):
        step = get_step(op)
        assert step.function is function
        assert step.motion_param == motion_param and step.produces == produces
        accepted = inspect.signature(function).parameters
        for param in step.params:
            assert param.name in accepted, (op, param.name)
            if not param.required:
                assert accepted[param.name].default == param.default, (op, param.name)


# ------------------------------------------------------------- the slope limit
#: Output peak joint speed / the faster input's, aligning two styles of a walk (the
#: issue's criterion): the output is on the reference's timeline, so it should move no
#: faster than the inputs by more than this. (The aligned clip's own peak cannot be the
#: baseline: the elderly walk has 414 frames to the normal walk's 273, so any alignment
#: plays it 1.5x faster on average.) Before the Sakoe-Chiba pattern (slope limit 2) the
#: normal walks against the exhausted ones gave 1.6-1.8x; now at most 1.44x.
PEAK_SPEED_RATIO = 1.5
BANDAI_WALK = "bandai-namco/dataset-2/dataset-2_walk_{}.bvh"
#: Walk styles of the Bandai set aligned with the normal walks: the elderly walk is 1.5x
#: as long (the default limit is raised for it), the exhausted ones start out of phase
#: (the path must catch up), the others are shorter.
STYLES = ("elderly_001", "exhausted_001", "exhausted_002", "feminine_001", "masculine_001",
          "active_001", "youthful_001")
NORMALS = ("normal_001", "normal_002")


def peak_joint_speed(motion):
    from mocapcli.core.kinematics import world_positions

    pos = world_positions(motion)
    return float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=-1)) / motion.frame_time)


@pytest.fixture(scope="module")
def walks(real_data):
    return {s: read_bvh(str(real_file(real_data, BANDAI_WALK.format(s))))
            for s in NORMALS + STYLES}


@pytest.mark.parametrize("normal", NORMALS)
def test_default_alignment_of_walk_styles_does_not_fast_forward(walks, normal):
    # Every style onto the normal walk and the normal walk onto every style, whole clips.
    speeds = {name: peak_joint_speed(clip) for name, clip in walks.items()}
    worst = {}
    for style in STYLES:
        for ref, other in ((normal, style), (style, normal)):
            res = D.align(walks[ref], walks[other])
            out = peak_joint_speed(res.motion)
            worst[ref, other] = out / max(speeds[ref], speeds[other])
            rep = res.report()
            limit = rep["slope_limit"]
            assert rep["max_slope"] == D.DEFAULT_MAX_SLOPE and limit >= D.DEFAULT_MAX_SLOPE
            # The time map plays the source no faster or slower than the limit allows,
            # frame to frame, and so no joint moves faster than limit x its own peak.
            assert rep["max_local_slope"] <= limit * (1 + REL)
            assert rep["min_local_slope"] >= (1 - REL) / limit
            assert out <= limit * speeds[other] * (1 + SAMPLING)
            assert rep["worst_slope"] <= limit * (1 + REL)
            if limit > D.DEFAULT_MAX_SLOPE:
                # Raised only as far as the lengths need: the next step down cannot fit.
                n, m = walks[ref].n_frames, walks[other].n_frames
                assert max(n, m) / min(n, m) > D.DEFAULT_MAX_SLOPE
                with pytest.raises(MotionError, match="cannot be aligned"):
                    D.align(walks[ref], walks[other], max_slope=limit - 1 / D.MAX_DIAGONALS)
    assert max(worst.values()) <= PEAK_SPEED_RATIO, worst


#: Sampling a clip between frames (slerp of the rotations, then forward kinematics) can
#: move a joint slightly faster than the straight line between the two frames' positions.
SAMPLING = 0.01


@pytest.mark.parametrize("features", ["positions", "rotations"])
def test_without_a_limit_the_path_fast_forwards(walks, features):
    normal, elderly = walks["normal_001"], walks["elderly_001"]
    inputs = max(peak_joint_speed(normal), peak_joint_speed(elderly))
    res = D.align(normal, elderly, features=features)
    assert peak_joint_speed(res.motion) <= PEAK_SPEED_RATIO * inputs
    free = D.align(normal, elderly, features=features, max_slope=0)
    assert peak_joint_speed(free.motion) > 3 * inputs
    assert free.report()["worst_slope"] > 10 and free.report()["max_slope"] is None


def test_path_slopes_are_in_time_and_finite_for_freezes():
    # 4 reference frames on one source frame (a freeze), then a 3-step horizontal run.
    path = np.array([(0, 0), (1, 0), (2, 0), (3, 0), (4, 1), (4, 2), (4, 3), (4, 4), (5, 5)])
    lo, hi = D.path_slopes(path, (1, 1))
    assert hi == pytest.approx(2.5)          # centre of row 4 is 2.5, of row 3 is 0
    assert lo == pytest.approx(1 / 2.5)      # along the source: column 0's rows centre 1.5
    # Source at twice the reference's frame rate: frames count half.
    lo2, hi2 = D.path_slopes(path, (1, 1), time_ratio=0.5)
    assert (lo2, hi2) == pytest.approx((lo * 0.5, hi * 0.5))


def test_slope_pattern_is_sakoe_chiba_and_scales_with_the_frame_rate_ratio():
    assert D.slope_pattern(2, 1 / 30, 1 / 30) == (1, 1)      # H D H D: twice as fast
    assert D.slope_pattern(1.5, 1 / 30, 1 / 30) == (1, 2)    # H D D: 1.5x
    assert D.slope_pattern(3, 1 / 30, 1 / 30) == (2, 1)
    assert D.slope_pattern(1.75, 1 / 30, 1 / 30) == (3, 4)
    assert D.slope_pattern(0, 0.1, 0.1) is None and D.slope_pattern(None, 0.1, 0.1) is None
    # 120 fps onto 30 fps: playing as recorded is 4 source frames per reference frame,
    # and twice as fast is 8: runs of up to 7 horizontal steps.
    assert D.slope_pattern(2, 1 / 30, 0.00833333) == (7, 1)
    assert D.slope_pattern(1.5, 1 / 120, 1 / 30) == (5, 1)
    for limit in (1.25, 1.5, 5 / 3, 2, 2.5, 4):
        pattern = D.slope_pattern(limit, 1 / 30, 1 / 30)
        assert D.pattern_slope(pattern, 1 / 30, 1 / 30) == pytest.approx(limit)
    with pytest.raises(MotionError, match="at least 1.25"):
        D.slope_pattern(1.1, 1 / 30, 1 / 30)


def test_the_default_pattern_bounds_the_path_and_the_warp(clips):
    res = D.align(clips["bandai1"], clips["bandai3"])
    rep = res.report()
    assert (rep["max_run"], rep["min_diagonals"], rep["slope_limit"]) == (1, 2, 1.5)
    assert pattern_holds(res.path, 1, 2)
    assert 1 / 1.5 - REL <= rep["path_slope_min"] and rep["path_slope_max"] <= 1.5 + REL
    assert rep["worst_slope"] == pytest.approx(max(rep["path_slope_max"],
                                                   1 / rep["path_slope_min"]))
    assert 1 / 1.5 - REL <= rep["min_local_slope"] <= rep["max_local_slope"] <= 1.5 + REL


def test_a_huge_slope_limit_is_no_limit_and_allocates_nothing(clips, monkeypatch):
    a, b = clips["bandai1"], clips["bandai3"]
    free = D.align(a, b, max_slope=0)
    # The slope DP keeps a buffer per allowed run length: it must not run at all.
    monkeypatch.setattr(core, "_dp_slope", lambda *args, **kw: pytest.fail("slope DP ran"))
    huge = D.align(a, b, max_slope=10**9)
    assert np.array_equal(huge.path, free.path) and huge.cost == free.cost
    assert huge.report()["max_run"] is None and huge.report()["max_slope"] == 10**9
    assert core.dtw(core.SquaredEuclidean(np.zeros((5, 1)), np.zeros((9, 1))),
                    max_slope=10**9).path is not None


def test_clips_too_different_in_length_raise_the_default_or_say_what_to_do():
    a = walk(40)
    long = walk(120)
    # The default limit is raised as far as the lengths need (3x), no further.
    res = D.align(a, long)
    assert res.report()["slope_limit"] == pytest.approx(3.0)
    assert res.report()["max_local_slope"] <= 3 + REL
    # A limit given is kept, and refused if it cannot align the clips.
    with pytest.raises(MotionError, match="raise max_slope, or give 0 for no limit"):
        D.align(a, long, max_slope=2)
    assert D.align(a, long, max_slope=0).motion.n_frames == 40
    assert D.align(a, long, max_slope=3).report()["longest_horizontal_run"] <= 2


def test_long_run_limits_keep_their_backtracking(clips):
    # Runs above 127 steps do not fit int8 run-length flags: the traced path must still
    # be the one whose cost the DP found.
    short, a = clips["bandai1"].frames(slice(0, 40)), clips["bandai1"]
    x, y = (f.stacked(0.0) for f in D.feature_pair(short, a))
    cost = core.SquaredEuclidean(x, y)
    res = core.dtw(cost, max_slope=200)
    assert 127 < max(core.path_runs(res.path)) <= 200
    d = cost.block(0, len(x), 0, len(y))
    assert path_cost(d, res.path, 2) == pytest.approx(res.total, rel=REL)
    assert res.total >= core.dtw(cost).total * (1 - REL)


@pytest.mark.parametrize("slope", [1.5, 2.0, 3.0])
def test_search_and_align_mean_the_same_slope_limit(slope):
    """``max_slope`` is one quantity in both operations (the clip plays at most S times
    faster or slower): the best whole-clip match costs what the alignment costs. It was
    a run count in dtw-search (P runs: slope P + 1), so S = 2 gave dtw-align's S = 3."""
    from mocapcli.samples import walk as sample_walk
    from mocapcli.samples import walk_fast
    query, clip = sample_walk(), walk_fast()
    found = D.search(query, {"fast": clip}, max_slope=slope).matches[0].cost
    aligned = D.align(query, clip, max_slope=slope).report()["cost"]
    assert found == pytest.approx(aligned, rel=1e-12)
    looser = D.align(query, clip, max_slope=slope + 1).report()["cost"]
    assert looser < aligned          # a different limit would be told apart
