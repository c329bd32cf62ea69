"""`bench tasks`' suite variants (gaze-dependent and named), confirmation protocol and Ray
executor, without playing a task in the simulator."""

from __future__ import annotations

import sys

import pytest

from glance_say_bt.bench import tasks as bench_tasks
from glance_say_bt.bench.ray_runs import RayMissingError, import_ray, run_on_ray
from glance_say_bt.bench.tasks import Episode, _check_run_args, _episodes, _main_table


def test_both_variants_play_s3_and_s4_and_carry_the_protocol() -> None:
    work = _episodes(False, 2, bench_tasks.DEFAULT_METHODS, False,
                     variants=("gaze", "named"), confirm="none")
    files = {e.suite_file for e in work}
    assert {"s3", "s4", "s3_gaze", "s4_gaze", "s4_grid"} <= files
    assert {e.confirm for e in work} == {"none"}
    assert all(e.variant == "named" for e in work if e.suite == "s4_grid")
    # the default: one task per suite, variant and seed, no FreeView; rotating over seeds
    for variant in ("gaze", "named"):
        for suite in ("s3", "s4"):
            mine = [e for e in work if e.suite == suite and e.variant == variant
                    and e.method == "ours"]
            assert len(mine) == 2 and mine[0].task != mine[1].task, (variant, suite)
    assert "freeview" not in bench_tasks.DEFAULT_METHODS
    full = _episodes(False, 1, bench_tasks.MAIN_METHODS, True, variants=("gaze",))
    from glance_say_bt.harness.tasks import load_tasks
    assert {e.task for e in full if e.suite == "s3"} == set(load_tasks("s3_gaze").ids)


def test_bad_variant_or_protocol_is_named() -> None:
    with pytest.raises(ValueError, match=r"suite variant.*'eyes'"):
        _check_run_args(("ours",), "given", None, "eyes")
    with pytest.raises(ValueError, match=r"confirm.*'maybe'"):
        _check_run_args(("ours",), "given", None, "both", "maybe")


def test_each_table_says_its_variant_and_protocol() -> None:
    summary: dict = {"main": {}}
    gaze = _main_table([], ("ours",), {"ours": "ours"}, 2, summary, "gaze", "while-moving")
    named = _main_table([], ("ours",), {"ours": "ours"}, 2, summary, "named", "none")
    assert "gaze-dependent" in gaze.title and "confirm while-moving" in gaze.title
    assert "gaze-dependent" not in named.title and "confirm none" in named.title
    assert "look-alikes" in gaze.caption and "first inference" in named.caption
    assert set(summary) >= {"main", "main_gaze"}


def test_the_episode_passes_the_protocol_to_the_runner(monkeypatch: pytest.MonkeyPatch) -> None:
    import glance_say_bt.harness.task_runner as runner

    seen: dict = {}

    def fake_run_task(task, seed, **kw):  # type: ignore[no-untyped-def]
        seen.update(kw, task=task.id)
        return runner.TaskResult(task.id, seed)

    monkeypatch.setattr(runner, "run_task", fake_run_task)
    out = bench_tasks._run_episode(Episode("s3", "pick_that_one_put_in_bowl", 0, "ours",
                                           variant="gaze", confirm="while-moving"))
    assert out["error"] is None, out["error"]
    assert seen["confirm"] == "while-moving" and seen["task"] == "pick_that_one_put_in_bowl"
    bench_tasks._run_episode(Episode("s4", "block_under_lid", 0, "ours",
                                     perception="perceived", detector="onnx"))
    assert seen["perception"] == "perceived" and seen["detector"] == "onnx"


def test_the_learned_detector_needs_perceived_frames() -> None:
    with pytest.raises(ValueError, match="needs --perception perceived"):
        _check_run_args(("ours",), "given", None, "both", "paper", "onnx")
    with pytest.raises(ValueError, match=r"detector.*'yolo'"):
        _check_run_args(("ours",), "perceived", None, "both", "paper", "yolo")
    _check_run_args(("ours",), "perceived", None, "both", "paper", "onnx")
    from glance_say_bt.harness.task_runner import run_task
    from glance_say_bt.harness.tasks import load_tasks

    with pytest.raises(ValueError, match="needs perception='perceived'"):
        run_task(load_tasks("s4").task("block_under_lid"), 0, detector="onnx")


class _FakeRay:
    """Ray's calls that run_on_ray makes; tasks finish in reverse order."""

    def __init__(self) -> None:
        self.inited: dict | None = None
        self.shut = False

    def is_initialized(self) -> bool:
        return self.inited is not None

    def init(self, **kw):  # type: ignore[no-untyped-def]
        self.inited = kw

    def shutdown(self) -> None:
        self.shut = True

    def remote(self, num_cpus: int):  # type: ignore[no-untyped-def]
        def wrap(fn):  # type: ignore[no-untyped-def]
            class Task:
                @staticmethod
                def remote(w):  # type: ignore[no-untyped-def]
                    return ("ref", w, fn(w))
            return Task
        return wrap

    def wait(self, pending, num_returns):  # type: ignore[no-untyped-def]
        return [pending[-1]], pending[:-1]

    def get(self, ref):  # type: ignore[no-untyped-def]
        return ref[2]


def test_runs_on_ray_come_back_in_the_work_order() -> None:
    ray = _FakeRay()
    assert run_on_ray(lambda x: x * 10, [1, 2, 3], "ray://head:10001", ray=ray) == [10, 20, 30]
    assert ray.inited and ray.inited["address"] == "ray://head:10001" and ray.shut
    local = _FakeRay()
    run_on_ray(lambda x: x, [1], "local", ray=local)
    assert local.inited and "address" not in local.inited and "num_cpus" in local.inited


def test_a_missing_ray_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    with pytest.raises(RayMissingError, match=r"glance-say-bt\[ray\]"):
        import_ray()
    from glance_say_bt.cli import main

    with pytest.raises(SystemExit) as exc:
        sys.exit(main(["bench", "tasks", "--quick", "--ray", "--out", "/tmp/no-ray-run"]))
    assert exc.value.code == 2
