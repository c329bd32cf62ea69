"""``bench intent --sweep`` (bench/intent_sweep.py): its numbers depend only on the seeds,
not on the order units run in nor on Ray; its axes reach the episodes; bad input exits 2."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace

import numpy as np
import pytest

from glance_say_bt.bench import intent_sweep as sweep
from glance_say_bt.cli import main as cli_main
from glance_say_bt.sim.gaze import simulate_dynamic_episode, simulate_static_episode

#: a tiny sweep: two axes, two methods, two seeds, short episodes
TINY = sweep.SweepConfig(seeds=(0, 1), axes=("noise", "lag"), methods=("knn", "sticky-glance"),
                         n_trials=2, n_switches=1, quick=True)


def _reordered(order):
    """An executor that runs the units in another order (as Ray may) and returns them in
    the units' order."""

    def execute(work, advance):
        out = [None] * len(work)
        for k in order(len(work)):
            out[k] = sweep.run_unit(work[k])
            advance()
        return out

    return execute


def test_the_same_seeds_give_the_same_numbers_whatever_the_order():
    first = sweep.run(TINY, sweep.local_executor)
    again = sweep.run(TINY, sweep.local_executor)
    backwards = sweep.run(TINY, _reordered(lambda n: reversed(range(n))))
    shuffled = sweep.run(TINY, _reordered(lambda n: np.random.default_rng(9).permutation(n)))
    assert first["axes"] == again["axes"] == backwards["axes"] == shuffled["axes"]


def test_other_seeds_give_other_numbers():
    a = sweep.run(TINY, sweep.local_executor)
    b = sweep.run(replace(TINY, seeds=(2, 3)), sweep.local_executor)
    assert a["axes"] != b["axes"]


def test_the_episode_seed_depends_on_seed_model_axis_and_point():
    base = sweep.episode_seed(0, "gaze", "noise", 1)
    assert base == sweep.episode_seed(0, "gaze", "noise", 1)
    others = {sweep.episode_seed(1, "gaze", "noise", 1), sweep.episode_seed(0, "oculomotor",
              "noise", 1), sweep.episode_seed(0, "gaze", "bias", 1),
              sweep.episode_seed(0, "gaze", "noise", 2)}
    assert base not in others and len(others) == 4


def test_every_unit_is_scored_and_summed_per_point_and_method():
    result = sweep.run(TINY, sweep.local_executor)
    assert result["config"]["units"] == len(sweep.units(TINY, ["knn", "sticky-glance"]))
    for axis in TINY.axes:
        a = result["axes"][axis]
        assert a["points"] == list(sweep.AXES[axis].quick_points)
        for model in sweep.MODELS:
            for name in TINY.methods:
                cells = a["models"][model][name]
                assert len(cells) == len(a["points"])
                for c in cells:
                    assert c["tracking_rate"]["n"] == len(TINY.seeds)
                    assert 0.0 <= c["selection_accuracy"]["mean"] <= 1.0


def test_the_default_point_of_the_gaze_model_is_bench_intents_simulator():
    static, dynamic = sweep.episodes("gaze", sweep.DEFAULT, 5, 3, 2)
    np.testing.assert_array_equal(static.gaze_px, simulate_static_episode(5, n_trials=3).gaze_px)
    np.testing.assert_array_equal(dynamic.gaze_px,
                                  simulate_dynamic_episode(5, n_switches=2).gaze_px)


def _neighbours_overlap(ep) -> bool:
    a, b = ep.objects[0]["block_00"], ep.objects[0]["block_01"]
    return abs(a.cx - b.cx) < a.a + b.a


@pytest.mark.parametrize("model", sweep.MODELS)
def test_the_axes_reach_both_models_episodes(model):
    default = sweep.episodes(model, sweep.DEFAULT, 1, 3, 1)
    assert not _neighbours_overlap(default[0])
    overlap = sweep.episodes(model, replace(sweep.DEFAULT, gap_deg=-1.0), 1, 3, 1)
    assert _neighbours_overlap(overlap[0])
    fast = sweep.episodes(model, replace(sweep.DEFAULT, rate_hz=50.0), 1, 3, 1)
    assert fast[0].dt_s == pytest.approx(0.02) and fast[1].dt_s == pytest.approx(0.02)
    assert len(fast[1]) * 0.02 == pytest.approx(len(default[1]) * 0.1, rel=0.1)
    noisy = sweep.episodes(model, replace(sweep.DEFAULT, noise_deg=2.5), 1, 3, 1)
    err = [np.nanmedian(np.hypot(*(ep.gaze_px - ep.eye_true_px).T)) for ep in
           (default[0], noisy[0])]
    assert err[1] > 2.5 * err[0]
    big = sweep.episodes(model, replace(sweep.DEFAULT, size_scale=1.8), 1, 3, 1)
    assert big[1].objects[0]["object_0"].a == pytest.approx(
        1.8 * default[1].objects[0]["object_0"].a)
    still = sweep.episodes(model, replace(sweep.DEFAULT, speed_deg_s=0.0), 1, 3, 1)[1]
    assert still.objects[0]["object_0"] == still.objects[-1]["object_0"]


def test_methods_come_from_bench_intents_registry():
    from glance_say_bt.bench.intent import method_factories

    assert sweep.resolve_methods(replace(TINY, methods=None)) == list(method_factories())
    with pytest.raises(ValueError, match="nope"):
        sweep.resolve_methods(replace(TINY, methods=("nope",)))


def test_bad_axes_and_flags_exit_2_naming_them(tmp_path, capsys):
    assert cli_main(["bench", "intent", "--sweep", "--no-ray", "--axes", "noise,wobble",
                     "--out", str(tmp_path)]) == 2
    assert "wobble" in capsys.readouterr().out
    assert cli_main(["bench", "intent", "--axes", "noise", "--out", str(tmp_path)]) == 2
    assert "--sweep" in capsys.readouterr().out
    assert cli_main(["bench", "intent", "--sweep", "--speed", "--out", str(tmp_path)]) == 2


def test_without_ray_the_sweep_names_the_extra_and_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails as if not installed
    code = cli_main(["bench", "intent", "--sweep", "--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 2 and "Traceback" not in out
    assert "'ray' extra" in out and "--no-ray" in out
    assert not (tmp_path / "intent_sweep.json").exists()


@pytest.mark.slow
def test_a_sweep_through_a_local_ray_equals_the_in_process_run(tmp_path, capsys):
    """The one test that starts Ray (a few seconds): the CLI's --sweep on a local Ray."""
    args = ["bench", "intent", "--sweep", "--quick", "--axes", "lag", "--methods", "knn",
            "sticky-glance", "--out", str(tmp_path)]
    assert cli_main(args) == 0
    printed = capsys.readouterr().out
    assert "pursuit lag" in printed
    on_ray = json.loads((tmp_path / "intent_sweep.json").read_text())
    assert on_ray["executor"] == "ray local"
    assert (tmp_path / "intent_sweep_lag.png").stat().st_size > 1000
    cfg = replace(sweep.SweepConfig.quick_config(), axes=("lag",), methods=("knn",
                                                                             "sticky-glance"))
    local = json.loads(json.dumps(sweep.run(cfg, sweep.local_executor)["axes"]))
    assert on_ray["axes"] == local
    rates = [c["tracking_rate"]["mean"] for c in on_ray["axes"]["lag"]["models"]["gaze"]["knn"]]
    assert all(math.isfinite(r) for r in rates)


def _behind_deg(ep) -> float:
    """Median distance of the noise-free eye behind the pursued object, along its motion."""
    eye = np.degrees(ep.camera.px_to_angles(ep.eye_true_px))
    errs = []
    for tr in ep.trials:
        track = ep.object_tracks_deg[tr.target]
        for k in range(tr.start + 15, tr.end - 1):
            v = track[k + 1] - track[k]
            if np.hypot(*v) > 0:
                errs.append(-float(np.dot(eye[k] - track[k], v / np.hypot(*v))))
    return float(np.median(errs))


@pytest.mark.parametrize("model", sweep.MODELS)
def test_the_lag_axis_puts_both_models_eyes_behind_the_target(model):
    def behind(lag_s: float) -> float:
        c = replace(sweep.DEFAULT, pursuit_lag_s=lag_s, noise_deg=0.0)
        return float(np.mean([_behind_deg(sweep.episodes(model, c, s, 2, 2)[1])
                              for s in range(2)]))

    assert behind(0.3) - behind(0.0) == pytest.approx(10.0 * 0.3, abs=1.0)


# --------------------------------------------------------------------------- standing
def _result(per_seed: dict[str, list[list[float]]]) -> dict:
    """A sweep result by hand: one axis, one model, one point per list entry; the same
    per-seed values for tracking and selection."""
    rows = {name: [{"tracking_rate": {"mean": float(np.mean(v))},
                    "selection_accuracy": {"mean": float(np.mean(v))},
                    "per_seed": {"tracking_rate": v, "selection_accuracy": v}} for v in pts]
            for name, pts in per_seed.items()}
    n_points = len(next(iter(per_seed.values())))
    return {"config": {"methods": list(per_seed)},
            "axes": {"noise": {"points": [float(i) for i in range(n_points)],
                               "models": {"gaze": rows}}}}


def test_standing_pairs_the_method_with_the_best_baseline_and_grades_it():
    result = _result({
        "sticky-glance+": [[0.9, 0.9, 0.9], [0.80, 0.90, 0.70], [0.5, 0.5, 0.5]],
        "knn": [[0.8, 0.8, 0.8], [0.82, 0.91, 0.74], [0.9, 0.9, 0.9]],
        "fixation (paper)": [[0.85, 0.85, 0.85], [0.5, 0.5, 0.5], [0.95, 0.96, 0.94]],
        "sticky-glance": [[1.0, 1.0, 1.0]] * 3,  # not a baseline: never the rival
    })
    st = sweep.standing(result)
    cells = [c for c in st["cells"] if c["metric"] == "tracking"]
    assert [c["best"] for c in cells] == ["fixation (paper)", "knn", "fixation (paper)"]
    assert [c["verdict"] for c in cells] == ["above", "tie", "below"]
    assert cells[1]["diff"] == pytest.approx(np.mean([-0.02, -0.01, -0.04]))
    assert cells[1]["half_width"] > abs(cells[1]["diff"])
    table = sweep.standing_table(st)
    assert table.rows[0][2:5] == ["1", "1", "1"]
    assert "BELOW" in table.rows[0][5] and "knn" in table.rows[0][5]


def test_standing_needs_the_method_and_a_baseline():
    assert sweep.standing(_result({"knn": [[0.5, 0.6]]})) is None
    assert sweep.standing(_result({"sticky-glance+": [[0.5, 0.6]]})) is None


def test_a_sweep_keeps_each_seeds_value_for_the_paired_comparison():
    cfg = replace(TINY, methods=("knn", "sticky-glance+"), axes=("lag",))
    result = sweep.run(cfg, sweep.local_executor)
    for cells in result["axes"]["lag"]["models"]["gaze"].values():
        for c in cells:
            vals = c["per_seed"]["selection_accuracy"]
            assert len(vals) == len(cfg.seeds)
            assert np.mean(vals) == pytest.approx(c["selection_accuracy"]["mean"])
    st = sweep.standing(result)
    assert {c["best"] for c in st["cells"]} == {"knn"}
    assert len(st["cells"]) == 2 * len(sweep.MODELS) * len(cfg.points("lag"))
