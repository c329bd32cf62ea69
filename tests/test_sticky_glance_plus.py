"""StickyGlancePlus: the hypothesis set of sticky-glance (properties), each failure of the
paper's rule it fixes on a hand-made stream (the paper's StickyGlance fails the same stream),
the paper-configured baselines' behaviour, and the ``--intent`` choice of the trees."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glance_say_bt.intent import Ellipse, StickyGlance, StickyGlancePlus
from glance_say_bt.intent.baselines import PAPER_BASELINES, HMMIntent, LSTMIntent
from glance_say_bt.intent.choice import INTENT_CHOICES, make_intent

coord = st.floats(-200, 1600, allow_nan=False)
ellipses = st.builds(
    Ellipse,
    cx=st.floats(0, 1400),
    cy=st.floats(0, 1400),
    a=st.floats(2, 200),
    b=st.floats(2, 200),
    angle=st.floats(-math.pi, math.pi),
)
gaze_or_none = st.one_of(st.none(), st.tuples(coord, coord))
scene = st.dictionaries(st.sampled_from("abcdefgh"), ellipses, min_size=1, max_size=8)
#: a scene that moves: one mapping per frame, the same keys, each object shifted
moving = st.tuples(scene, st.lists(st.tuples(coord, coord), min_size=1, max_size=4))


# --------------------------------------------------------------------------- properties
@settings(max_examples=100, deadline=None)
@given(scene, st.lists(gaze_or_none, min_size=1, max_size=30))
def test_confidence_stays_in_unit_interval_and_keys_follow_the_objects(objects, stream) -> None:
    est = StickyGlancePlus()
    for g in stream:
        conf = est.update(g, objects)
        assert all(0.0 <= c <= 1.0 for c in conf.values())
        assert set(conf) == set(objects)
        assert est.intents == {k for k, c in conf.items() if c >= est.c_min}
        assert est.target is None or conf[est.target] == max(conf.values())


@settings(max_examples=100, deadline=None)
@given(scene, st.tuples(coord, coord), st.tuples(coord, coord), st.tuples(coord, coord))
def test_evidence_is_bounded(objects, prev, cur, shift) -> None:
    from glance_say_bt.camera import ellipse_array

    _, arr = ellipse_array(objects)
    motion = np.full(len(arr), complex(*shift) / 100.0)
    e = StickyGlancePlus().evidence(arr, motion, np.full(len(arr), complex(*prev)), complex(*cur))
    assert np.all(np.isfinite(e)) and np.all((e >= -2.0) & (e <= 2.0))


@settings(max_examples=100, deadline=None)
@given(scene, st.lists(gaze_or_none, min_size=1, max_size=30), st.randoms(use_true_random=False))
def test_result_does_not_depend_on_key_order(objects, stream, rnd) -> None:
    keys = list(objects)
    rnd.shuffle(keys)
    shuffled = {k: objects[k] for k in keys}
    a, b = StickyGlancePlus(), StickyGlancePlus()
    for g in stream:
        assert a.update(g, objects) == b.update(g, shuffled)
        assert a.intents == b.intents


@settings(max_examples=100, deadline=None)
@given(moving, st.lists(st.tuples(coord, coord), min_size=2, max_size=20), st.data())
def test_none_changes_nothing(scene_and_shifts, stream, data) -> None:
    """Missing samples anywhere (objects moving meanwhile) leave every confidence as it was,
    and the stream's valid samples give the same result as without the gaps."""
    objects, shifts = scene_and_shifts
    frames = [
        {k: Ellipse(e.cx + dx * i, e.cy + dy * i, e.a, e.b, e.angle) for k, e in objects.items()}
        for i, (dx, dy) in enumerate(shifts)
    ]
    a, b = StickyGlancePlus(), StickyGlancePlus()
    for i, g in enumerate(stream):
        frame = frames[i % len(frames)]
        a.update(g, frame)
        for _ in range(data.draw(st.integers(0, 2))):
            before = dict(b.confidence)
            out = b.update(None, frames[data.draw(st.integers(0, len(frames) - 1))])
            assert not before or out == before
        b.update(g, frame)
    assert dict(a.confidence) == dict(b.confidence)


def test_new_key_starts_at_zero_removed_key_is_dropped_and_reset_clears() -> None:
    objs = {"cup": Ellipse(400, 400, 40, 30)}
    est = StickyGlancePlus()
    for g in [(250, 400), (330, 400), (400, 400)]:
        est.update(g, objs)
    assert est.target == "cup"
    conf = est.update(None, {**objs, "bowl": Ellipse(600, 400, 40, 30)})
    assert conf["bowl"] == 0.0
    assert "cup" not in est.update((600, 400), {"bowl": Ellipse(600, 400, 40, 30)})
    est.reset()
    assert est.target is None and dict(est.confidence) == {} and est.last_gaze is None


def test_one_sample_entering_selects_no_dwell_no_switching_prior() -> None:
    """What makes sticky-glance fast is kept: the first sample inside selects."""
    objs = {"cup": Ellipse(400, 400, 40, 30), "bowl": Ellipse(700, 400, 40, 30)}
    est = StickyGlancePlus()
    est.update((700, 400), objs)
    est.update((700, 402), objs)
    assert est.target == "bowl"
    est.update((400, 400), objs)  # one sample on the cup
    assert est.target == "cup"


@pytest.mark.parametrize(
    ("field", "value"),
    [("step", 0.0), ("noise_px", -1.0), ("inflate", math.nan), ("leave_sigmas", -0.1),
     ("kappa", math.inf), ("lag_samples", -1.0), ("tau", -5.0), ("leave_lag", -2.0)],
)
def test_bad_parameter_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field.split()[0]):
        StickyGlancePlus(**{field: value})


def test_overflowing_pixels_are_no_evidence_and_warn_nothing() -> None:
    import warnings

    est = StickyGlancePlus()
    objs = {"a": Ellipse(100, 100, 20, 20)}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for g in [(0, 0), (50, 60), (1e308, 1e308), (-1e308, 1e308)]:
            conf = est.update(g, objs)
    assert 0.0 <= conf["a"] <= 1.0


def test_malformed_gaze_and_objects_are_clear_errors() -> None:
    est = StickyGlancePlus()
    with pytest.raises(ValueError, match="gaze must be"):
        est.update("near the cup", {"cup": Ellipse(100, 100, 20, 10)})
    est.update((0.0, 0.0), {"cup": Ellipse(100, 100, 20, 10)})
    with pytest.raises(TypeError, match="'cup' must be an Ellipse"):
        est.update((1.0, 1.0), {"cup": (100, 100, 20, 10)})


# --------------------------------------------------------------------------- the fixes
def _run(est, stream):
    targets = []
    for g, objs in stream:
        est.update(g, objs)
        targets.append(est.target)
    return targets


def test_noisy_dwell_samples_just_off_the_outline_do_not_count_as_leaving() -> None:
    """Fix 1: a dwell whose noisy samples fall just outside the bare outline (within the
    tracker's noise) keeps the object; the paper's rule reads each as leaving (−0.6)."""
    objs = {"block": Ellipse(500, 500, 20, 16), "other": Ellipse(600, 500, 20, 16)}
    dwell = [(400, 500), (495, 502), (521, 500), (500, 519), (479, 499), (523, 504),
             (501, 481)]
    stream = [(g, objs) for g in dwell]
    assert _run(StickyGlancePlus(), stream)[-1] == "block"
    assert _run(StickyGlance(), stream)[-1] is None  # the paper's rule lost it


def test_a_step_no_longer_than_the_noise_is_weak_evidence() -> None:
    """Fix 2: outside every object, a noise-sized step towards an object gains it less than
    a saccade-sized one; the paper's rule reads the small step as a full approach."""
    objs = {"cup": Ellipse(500, 500, 20, 16)}
    plus, paper = StickyGlancePlus(), StickyGlance()
    for est in (plus, paper):
        est.update((600, 500), objs)
        est.update((594, 500), objs)  # 6 px towards the cup: less than the 9 px noise
    assert plus.confidence["cup"] < 0.3 * paper.confidence["cup"]
    assert paper.confidence["cup"] > 0.0


def test_a_sample_in_the_overlap_of_two_outlines_stays_with_the_object_held() -> None:
    """Fix 3: neighbour competition with hysteresis. Two touching blocks; the gaze dwells on
    the left one and one noisy sample lands in the overlap, nearer the right one's centre.
    The paper's rule enters the right block (+0.6) and leaves... nothing; ours keeps left."""
    objs = {"left": Ellipse(500, 500, 30, 30), "right": Ellipse(560, 500, 30, 30)}
    dwell = [(400, 500), (500, 500), (502, 498), (498, 503), (531, 500), (500, 501)]
    stream = [(g, objs) for g in dwell]
    plus = StickyGlancePlus()
    assert _run(plus, stream) [2:] == ["left"] * 4
    assert plus.confidence["right"] == 0.0
    paper = StickyGlance()
    _run(paper, stream)
    assert paper.confidence["right"] > 0.0  # the paper's rule let the neighbour gain


def test_pursuing_a_moving_object_reads_as_a_dwell() -> None:
    """Fix 4: the eye pursues a car at 25 px/sample with a trailer 45 px behind it; every
    other sample the eye trails by 26 px (off the car's outline, on the trailer's) before a
    catch-up. In each object's own frame that is a dwell on the car: the trailer never
    becomes an intent. The paper's rule makes it one at every trailing sample."""
    frames = []
    for i in range(12):
        cx = 300.0 + 25.0 * i
        objs = {"car": Ellipse(cx, 400, 20, 20), "trailer": Ellipse(cx - 45, 400, 20, 20)}
        lag = 26.0 if i % 2 == 1 else 8.0
        frames.append(((cx - lag, 402.0), objs))
    plus, paper = StickyGlancePlus(), StickyGlance()
    plus_intents, paper_intents = [], []
    for g, objs in frames:
        plus.update(g, objs)
        paper.update(g, objs)
        plus_intents.append(plus.intents)
        paper_intents.append(paper.intents)
    assert plus_intents[1:] == [{"car"}] * 11
    assert plus.confidence["car"] == 1.0
    assert sum("trailer" in i for i in paper_intents) >= 5  # the paper's rule: a false intent


# --------------------------------------------------------------------------- the paper's baselines
def _grid() -> dict[str, Ellipse]:
    return {"a": Ellipse(100, 100, 20, 20), "b": Ellipse(300, 100, 20, 20)}


def test_knn_as_in_the_paper_follows_only_the_last_point() -> None:
    est = PAPER_BASELINES["knn (paper)"]()
    for g in [(100, 100)] * 6 + [(300, 100)]:
        est.update(g, _grid())
    assert est.target == "b" and est.confidence["b"] == 1.0 and est.confidence["a"] == 0.0
    tuned = PAPER_BASELINES["knn (paper)"].func()  # the tuned class votes over 4
    for g in [(100, 100)] * 6 + [(300, 100)]:
        tuned.update(g, _grid())
    assert tuned.target == "a"


def test_fixation_as_in_the_paper_needs_five_samples() -> None:
    est = PAPER_BASELINES["fixation (paper)"]()
    targets = [(est.update((300, 100), _grid()), est.target)[1] for _ in range(6)]
    assert targets == [None, None, None, None, "b", "b"]


def test_distribution_as_in_the_paper_needs_three_samples_on_the_bare_outline() -> None:
    est = PAPER_BASELINES["distribution (paper)"]()
    targets = [(est.update((300, 100), _grid()), est.target)[1] for _ in range(4)]
    assert targets[0] is None and targets[2] == "b"
    est.reset()
    for _ in range(4):  # 1.3 radii from the centre: on the tuned margin, off the bare outline
        est.update((326, 100), _grid())
    assert est.target is None


def test_hmm_as_in_the_paper_averages_twenty_samples_first() -> None:
    est = PAPER_BASELINES["hmm (paper)"]()
    assert isinstance(est, HMMIntent) and est.average_window == 20
    targets = []
    for _ in range(21):
        est.update((300, 100), _grid())
        targets.append(est.target)
    assert targets[:19] == [None] * 19 and targets[-1] == "b"
    est.reset()
    for _ in range(20):  # half the window on each block: the average lies between them
        est.update((100, 100), _grid())
    for _ in range(10):
        est.update((300, 100), _grid())
    assert est.target != "b"
    with pytest.raises(ValueError, match="average_window"):
        HMMIntent(average_window=0)


def test_lstm_as_in_the_paper_reports_after_a_full_25_sample_window() -> None:
    est = PAPER_BASELINES["lstm (paper)"]()
    assert isinstance(est, LSTMIntent) and est.window == 25
    confs = [est.update((300, 100), _grid()) for _ in range(26)]
    assert all(c == {"a": 0.0, "b": 0.0} for c in confs[:24])
    assert confs[24]["b"] > confs[24]["a"]
    # the window forgets: 26 samples on a after b give what 26 on a alone give (the 26th
    # back is only the first window frame's g(t-1))
    for _ in range(26):
        est.update((100, 100), _grid())
    fresh = PAPER_BASELINES["lstm (paper)"]()
    for _ in range(26):
        fresh.update((100, 100), _grid())
    assert est.confidence["a"] == pytest.approx(fresh.confidence["a"], abs=1e-12)
    with pytest.raises(ValueError, match="window"):
        LSTMIntent(window=0)


# --------------------------------------------------------------------------- the trees' choice
def test_intent_choice_defaults_to_the_paper_rule() -> None:
    assert type(make_intent()) is StickyGlance
    assert type(make_intent("sticky-glance+")) is StickyGlancePlus
    assert set(INTENT_CHOICES) == {"sticky-glance", "sticky-glance+"}
    with pytest.raises(ValueError, match="--intent: unknown intent estimator 'magic'"):
        make_intent("magic")


def test_the_chosen_estimator_reaches_the_trees_that_commands_build(tmp_path) -> None:
    """``--intent`` is passed down, not set process-wide: a live session and a scenario run
    built with sticky-glance+ run it, and the next one built without runs the paper's."""
    from glance_say_bt.harness import scenarios
    from glance_say_bt.live.config import LiveConfig
    from glance_say_bt.live.session import LiveSession
    from glance_say_bt.testing.speech import CountingRecognizer
    from glance_say_bt.trees.sensing import TrackIntent

    def estimator(root):
        (leaf,) = [n for n in root.iterate() if isinstance(n, TrackIntent)]
        return type(leaf.estimator)

    run = scenarios.start("pour", intent="sticky-glance+")
    assert estimator(run.session.tree.root) is StickyGlancePlus
    assert estimator(scenarios.start("pour").session.tree.root) is StickyGlance
    config = LiveConfig(world="kinematic", matcher="keyword", intent="sticky-glance+")
    with LiveSession(config, recognizer=CountingRecognizer()) as live:
        assert estimator(live.session.tree.root) is StickyGlancePlus
    with pytest.raises(ValueError, match="intent"):
        LiveConfig(intent="magic")


def test_bench_registry_lists_both_configurations_and_sticky_glance_plus() -> None:
    from glance_say_bt.bench.intent import method_config, method_factories

    names = list(method_factories())
    for base in ("knn", "fixation", "distribution", "hmm", "lstm"):
        assert method_config(base) == "tuned" and method_config(base + " (paper)") == "paper"
    assert "sticky-glance+" in names and method_config("sticky-glance+") == "new"
    assert type(method_factories()["sticky-glance+"]()) is StickyGlancePlus


def test_samples_after_the_saccade_leave_the_reaction_time_out() -> None:
    """The after-saccade count starts at the primary saccade's onset: never more than the
    count from the instruction, and about two samples (0.2 s latency at 10 Hz) fewer."""
    from glance_say_bt.bench import intent_metrics as metrics
    from glance_say_bt.sim.gaze import simulate_static_episode

    ep = simulate_static_episode(3, n_trials=8)
    outcomes = metrics.selection_outcomes(ep, metrics.run_episode(StickyGlancePlus(), ep).targets)
    pairs = [(o.samples_to_select, o.samples_after_saccade) for o in outcomes
             if o.samples_after_saccade is not None]
    assert pairs and all(after <= total for total, after in pairs)
    assert np.median([t - a for t, a in pairs]) >= 2


# --------------------------------------------------------------------------- what the sweep broke
def _noisy_dwell(rng, centre, sigma_px, n):
    return [(centre[0] + dx, centre[1] + dy) for dx, dy in rng.normal(0.0, sigma_px, (n, 2))]


@pytest.mark.parametrize("sigma_px", [12.8, 25.6, 32.0])
def test_the_noise_estimate_follows_the_tracker_also_in_pursuit(sigma_px) -> None:
    """Fix 5 (adaptive noise): σ is estimated from the gaze's steps in the frame of the
    object nearest it, so a 10 °/s pursuit (13 px/sample) is not read as noise."""
    rng = np.random.default_rng(4)
    still, moving = StickyGlancePlus(), StickyGlancePlus()
    for i, (g, h) in enumerate(zip(_noisy_dwell(rng, (500, 500), sigma_px, 60),
                                   _noisy_dwell(rng, (0, 0), sigma_px, 60), strict=True)):
        still.update(g, {"cup": Ellipse(500, 500, 22, 17)})
        car = Ellipse(200 + 13.0 * i, 400, 22, 17)
        moving.update((car.cx + h[0], car.cy + h[1]), {"car": car})
    for est in (still, moving):
        assert est.noise_estimate_px == pytest.approx(sigma_px, rel=0.25)
    fixed = StickyGlancePlus(adapt_noise=False)
    for g in _noisy_dwell(rng, (500, 500), 32.0, 40):
        fixed.update(g, {"cup": Ellipse(500, 500, 22, 17)})
    assert fixed.noise_estimate_px == fixed.noise_px
    quiet = StickyGlancePlus()
    for g in _noisy_dwell(rng, (500, 500), 2.0, 40):
        quiet.update(g, {"cup": Ellipse(500, 500, 22, 17)})
    assert quiet.noise_estimate_px == quiet.noise_px  # never below the stated floor


def test_under_heavy_noise_a_dwell_holds_its_object() -> None:
    """Fix 5: 2.5° of noise (32 px) on a 22 × 17 px block between two neighbours. Outlines
    grown by the measured σ and the gaze averaged in each object's frame keep the block the
    target for most of the dwell; with σ fixed at 0.7° it is lost most of the time."""
    objs = {"left": Ellipse(430, 500, 22, 17), "mid": Ellipse(500, 500, 22, 17),
            "right": Ellipse(570, 500, 22, 17)}
    held = {"adaptive": [], "fixed": [], "paper": []}
    for seed in range(5):
        stream = _noisy_dwell(np.random.default_rng(seed), (500, 500), 32.0, 40)
        for name, est in (("adaptive", StickyGlancePlus()),
                          ("fixed", StickyGlancePlus(adapt_noise=False, smooth_max=1)),
                          ("paper", StickyGlance())):
            targets = _run(est, [(g, objs) for g in stream])
            held[name].append(np.mean([t == "mid" for t in targets[10:]]))
    assert np.mean(held["adaptive"]) > 0.8
    assert np.mean(held["fixed"]) < 0.6 and np.mean(held["paper"]) < 0.6


def test_a_lagging_pursuit_still_reads_as_a_dwell() -> None:
    """Fix 6 (pursuit lag): the eye trails a car moving 13 px/sample by 3 samples (39 px,
    beyond its 20 px outline grown by the noise). The car's outline swept back along its
    motion (at most ``max_lag_px``) still holds the gaze; without the sweep the car is lost
    (each sample reads as a leaving). The paper's rule keeps it here: it has no leaving
    outside the outline, only the trends, which stay level."""

    def frames():
        for i in range(20):
            car = Ellipse(300.0 + 13.0 * i, 400, 20, 20)
            bus = Ellipse(300, 600, 20, 20)
            yield (car.cx - 39.0, 401.0 + (i % 3)), {"car": car, "bus": bus}

    def held(est) -> float:
        return float(np.mean([t == "car" for t in _run(est, list(frames()))[5:]]))

    assert held(StickyGlancePlus()) == 1.0
    assert held(StickyGlancePlus(max_lag_samples=0.0)) < 0.5


def test_a_calibration_bias_is_measured_on_still_objects_and_read_out() -> None:
    """Fix 7 (calibration bias): the tracker reads 30 px (2.3°) right of where the eye looks
    at each of three blocks in turn. The median offset from the nearest still object's
    centre is the bias; read less it, the second round's targets are all right. Without it
    (``bias_window=0``) the neighbour to the right takes over part of each dwell; the paper's
    rule loses most of them."""
    objs = {"left": Ellipse(430, 500, 22, 17), "mid": Ellipse(500, 500, 22, 17),
            "right": Ellipse(570, 500, 22, 17)}

    def held(make) -> float:
        scores = []
        for seed in range(5):
            rng = np.random.default_rng(seed)
            est, hits = make(), []
            for _ in range(2):
                for key in objs:
                    for dx, dy in rng.normal(0.0, 6.0, (15, 2)):
                        est.update((objs[key].cx + 30.0 + dx, objs[key].cy + dy), objs)
                        hits.append(est.target == key)
            scores.append(np.mean(hits[45:]))  # the second round
        return float(np.mean(scores))

    assert held(StickyGlancePlus) > 0.99
    assert held(lambda: StickyGlancePlus(bias_window=0)) < 0.95
    assert held(StickyGlance) < 0.5


def test_the_lag_matchings_reach_follows_the_measured_lag() -> None:
    """Fix 6: the reach is the lag the gaze shows on the committed target plus a margin — a
    pursuit without lag keeps it short (a long reach costs tracking), a 3-sample lag
    stretches it to its cap."""
    def reach(behind_samples: float) -> float:
        est = StickyGlancePlus()
        for i in range(30):
            car = Ellipse(300.0 + 13.0 * i, 400, 20, 20)
            est.update((car.cx - 13.0 * behind_samples, 401.0 + (i % 3)), {"car": car})
        return est.lag_reach_samples

    assert reach(0.0) == pytest.approx(0.5, abs=0.1)
    assert reach(3.0) == pytest.approx(3.0)
    assert StickyGlancePlus(lag_margin=None).lag_reach_samples == 3.0
