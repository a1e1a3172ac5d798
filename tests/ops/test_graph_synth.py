"""Motion-graph synthesis (issue 15): joining walks, random walks, label scripts.

The graph is a small one over Bandai dataset-2 clips (walks, turns, runs: one skeleton),
built by ``tests/graph_support.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from graph_support import (
    joint_speeds,
    library_max_speed,
    load_library,
    planted_speeds,
    small_graph,
    source_contacts,
    transition_plants,
)

from mocapcli.errors import MotionError
from mocapcli.ops.graph.join import join_walk, walk_frames
from mocapcli.ops.graph.model import Segment
from mocapcli.ops.graph.walk import (
    frame_labels,
    label_switches,
    label_walk,
    parse_label_script,
    plays,
    random_walk,
)

pytestmark = pytest.mark.realdata

#: The brief's bound on the median ground speed of held plants across transitions.
PLANT_MEDIAN_M_S = 0.01
#: Bone lengths: the clips' translation channels are the offsets to the file's 6 digits
#: (1e-5 cm); a join only blends equal channels, so lengths stay within rounding of the
#: library's own.
BONE_TOL = 1e-9
#: The brief's bound on how far a label switch lands from where it was asked.
SWITCH_TOL_S = 0.5
SEED = 20261219
#: Frames replayed from the library are moved rigidly, which rounds their speeds.
SPEED_RTOL = 1e-9


@pytest.fixture(scope="module")
def graph(real_data):
    clips, names = load_library(real_data)
    return small_graph(clips, names)


@pytest.fixture(scope="module")
def long_walk(graph):
    walk = random_walk(graph, 120.0, np.random.default_rng(SEED))
    return walk, join_walk(graph, walk)


def test_a_walk_of_one_segment_is_the_clip(graph):
    clip = graph.clips[0]
    j = join_walk(graph, [Segment(0, 30, 120)])
    assert j.motion.n_frames == 91 and j.transitions == ()
    np.testing.assert_array_equal(j.motion.rotations, clip.rotations[30:121])
    np.testing.assert_array_equal(j.motion.translations, clip.translations[30:121])


def test_join_plays_each_segment_and_reports_each_transition(graph):
    p = plays(graph)
    k = int(p.of(0)[0])
    first = p.segment(k)
    nxt = int(p.dst[k])
    last = Segment(int(p.entry_clip[nxt]), int(p.entry_frame[nxt]),
                   int(p.entry_frame[nxt]) + 40)
    j = join_walk(graph, [first, last])
    assert j.motion.n_frames == walk_frames([first, last]) == first.last - first.first + 41
    # Before the switch the first clip plays untouched.
    n = first.last - first.first
    np.testing.assert_array_equal(j.motion.rotations[:n],
                                  graph.clips[first.clip].rotations[first.first:first.last])
    (t,) = j.transitions
    assert t["at_frame"] == n
    assert (t["from_clip"], t["from_frame"]) == (graph.clip_names[first.clip], first.last)
    assert (t["to_clip"], t["to_frame"]) == (graph.clip_names[last.clip], last.first)
    assert t["cost_m"] == pytest.approx(float(graph.edge_cost[p.edge[k]]))
    assert list(j.sources[n]) == [last.clip, last.first]


def test_a_join_that_is_not_a_transition_is_refused(graph):
    with pytest.raises(MotionError, match="no transition"):
        join_walk(graph, [Segment(0, 30, 60), Segment(1, 40, 80)])


def test_random_walks_are_reproducible(graph):
    a = random_walk(graph, 20.0, np.random.default_rng(1))
    b = random_walk(graph, 20.0, np.random.default_rng(1))
    c = random_walk(graph, 20.0, np.random.default_rng(2))
    assert a == b and a != c


def test_a_120_s_random_walk_never_stalls(graph, long_walk):
    walk, joined = long_walk
    dt = graph.frame_time
    assert joined.motion.n_frames == round(120.0 / dt)
    m = plays(graph).min_frames
    assert all(s.last - s.first >= m for s in walk[:-1])
    assert len(joined.transitions) == len(walk) - 1 >= 20
    # It keeps moving: the body root covers ground in every second of the two minutes.
    root = joined.motion.translations[:, graph.skeleton.body_root][:, [0, 2]] / 100.0
    per_second = np.linalg.norm(root[30::30] - root[:-30:30], axis=-1)
    assert per_second.min() > 0.3, per_second.min()


def test_joins_are_no_faster_than_the_library(graph, long_walk):
    """No joint moves faster, frame to frame, than the fastest joint of the library.
    (Per joint a crossfade can exceed that joint's own top speed by some 10-20 %: a
    blend's velocity also carries the weight's rate times the two poses' difference.)"""
    _, joined = long_walk
    fastest = library_max_speed(graph)
    speeds = joint_speeds(joined.motion)
    assert speeds.max() <= fastest.max() * (1 + SPEED_RTOL), (speeds.max(), fastest.max())


def test_plants_are_held_across_transitions(graph, long_walk):
    _, joined = long_walk
    mask, points, units = source_contacts(graph, joined.sources)
    held = transition_plants(joined, graph, mask)
    # The frames a join made: from each switch to the end of its plant hold (before the
    # switch the library clip plays as recorded, its own footskate included).
    made = np.zeros(joined.motion.n_frames, dtype=bool)
    for t in joined.transitions:
        made[t["at_frame"]:t["feet_held_frames"][1]] = True
    held &= made[:, None]
    v = planted_speeds(joined.motion, held, points, units)
    assert v.size > 100
    assert np.median(v) <= PLANT_MEDIAN_M_S, np.median(v)
    assert max(t["plant_error_m"] for t in joined.transitions) < 1e-3


def test_bone_lengths_stay_exact(graph, long_walk):
    _, joined = long_walk
    lib = np.concatenate([c.translations for c in graph.clips])
    lengths = np.linalg.norm(lib[:, 2:], axis=-1)
    out = np.linalg.norm(joined.motion.translations[:, 2:], axis=-1)
    assert np.all(out >= lengths.min(axis=0) - BONE_TOL)
    assert np.all(out <= lengths.max(axis=0) + BONE_TOL)


def _switches(graph, joined, script):
    shift = np.zeros(joined.motion.n_frames)
    for t in joined.transitions:
        shift[t["at_frame"]] = graph.blend_frames / 2
    return label_switches(frame_labels(graph, joined.sources), graph.label_names, script,
                          graph.frame_time, shift)


@pytest.mark.parametrize("text", ["walk:4s,run:3s,walk:4s", "run:2s,walk:5s"])
def test_label_switches_land_where_asked(graph, text):
    script = parse_label_script(text)
    walk, info = label_walk(graph, script)
    joined = join_walk(graph, walk)
    assert joined.motion.n_frames == round(sum(s.seconds for s in script) / graph.frame_time)
    assert info["mismatched_frames"] == 0
    switches = _switches(graph, joined, script)
    assert len(switches) == len(script) - 1
    for s in switches:
        assert abs(s["error_s"]) <= SWITCH_TOL_S, switches


def test_an_unknown_label_names_the_labels_there_are(graph):
    with pytest.raises(MotionError, match="no label .jump.: it has .*run, turn, walk"):
        label_walk(graph, parse_label_script("walk:2s,jump:1s"))


@pytest.mark.parametrize("text", ["walk", "walk:0s", "walk:-1,run:2", ""])
def test_bad_label_scripts(text):
    from mocapcli.errors import SpecError

    with pytest.raises(SpecError):
        parse_label_script(text)
