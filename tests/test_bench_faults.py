"""``glance-say bench faults --quick`` through the CLI: one table, the JSON shape, zero
crashes and invariant violations, every fault kind injected, and a stop in every primitive
and every dialogue state (the quick run is ~45 runs, two of them on the MuJoCo twin)."""

from __future__ import annotations

import io
import json

import pytest
from rich.console import Console

from glance_say_bt.bench import faults
from glance_say_bt.cli import main
from glance_say_bt.faults import FAULT_KINDS


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[int, str, dict]:
    out = tmp_path_factory.mktemp("faults")
    buf = io.StringIO()
    returned = faults.run(quick=True, out_dir=out, console=Console(file=buf, width=160),
                          jobs=2)
    result = json.loads((out / "faults.json").read_text())
    assert result["ok"] == returned["ok"]
    return (0 if result["ok"] else 1), buf.getvalue(), result | {
        "_png": (out / "faults.png").is_file()}


@pytest.mark.slow
def test_quick_bench_prints_one_table_and_writes_json_and_png(quick) -> None:
    code, text, result = quick
    assert text.count("Fault runs: safety and task completion under faults") == 1
    assert "total" in text and "runs (" in text and "matcher: keyword" in text
    assert result["_png"]
    (_title, table), = result["tables"].items()
    assert table["columns"][:3] == ["fault kind", "faults injected", "runs"]
    assert table["rows"][-1][0] == "total"
    assert int(table["rows"][-1][2]) == result["summary"]["runs"] == len(result["runs"])
    run = result["runs"][0]
    for key in ("kind", "seed", "injected", "outcome", "task_done", "safe_end", "crashes",
                "violations", "stops"):
        assert key in run
    assert code == (0 if result["ok"] else 1)


@pytest.mark.slow
def test_quick_bench_has_no_crashes_or_violations(quick) -> None:
    code, _text, result = quick
    bad = [(r["row"], r["seed"], r["errors"], r["violations"]) for r in result["runs"]
           if r["crashes"] or r["violations"]]
    assert bad == [] and code == 0 and result["ok"]
    stops = [s for r in result["runs"] for s in r["stops"]]
    assert stops and all(s["ended_safe"] for s in stops), [s["why"] for s in stops]


@pytest.mark.slow
def test_quick_bench_injects_every_kind_and_stops_everywhere(quick) -> None:
    _code, _text, result = quick
    assert set(result["summary"]["injected"]) == set(FAULT_KINDS)
    hits = result["summary"]["stop_hits"]
    for p in faults.PRIMITIVES:
        assert hits[f"stop in {p}"] >= 1, p
    for s in faults.STATES:
        assert hits[f"stop while {s}"] >= 1, s
    assert result["summary"]["stops_missed"] == []


def test_every_primitive_and_state_has_a_stop_row_and_a_window() -> None:
    rows = {label for label, *_ in faults._rows()}
    assert {f"stop in {p}" for p in faults.PRIMITIVES} <= rows
    assert {f"stop while {s}" for s in faults.STATES} <= rows
    assert {k for k in FAULT_KINDS if k != "stop"} <= rows
    assert set(faults.STOP_WINDOW_TICKS) == set(faults.PRIMITIVES) | set(faults.STATES)
    assert len(faults.work_list(faults.DEFAULT_RUNS, 0)) >= 500


def test_a_clean_run_of_each_primitive_is_done_and_safe() -> None:
    for name, case in faults.KIN_CASES.items():
        r = faults.run_one(faults.RunSpec("none", "stop", 7, case))  # no stop_at: no faults
        assert r["crashes"] == 0 and r["violations"] == [], (name, r["errors"])
        assert r["outcome"] == "done" and r["task_done"] and r["safe_end"], (name, r)


@pytest.mark.parametrize(("ok", "code"), [(True, 0), (False, 1)])
def test_the_cli_exit_code_says_whether_crashes_and_violations_are_zero(
        ok, code, monkeypatch, tmp_path) -> None:
    calls = []

    def fake_run(**kwargs):
        calls.append(kwargs)
        return {"ok": ok}

    monkeypatch.setattr(faults, "run", fake_run)
    argv = ["bench", "faults", "--quick", "--out", str(tmp_path), "--runs", "7", "--jobs", "1",
            "--seed", "3"]
    assert main(argv) == code
    assert calls[0]["runs"] == 7 and calls[0]["jobs"] == 1 and calls[0]["seed"] == 3
    assert calls[0]["quick"] is True


def test_an_object_on_the_floor_is_dropped_not_in_mid_air_and_is_named() -> None:
    import dataclasses

    from glance_say_bt.robot.kinematic import KinematicRobot
    from glance_say_bt.spatial import Pose
    from glance_say_bt.testing import MockScene

    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    case = faults.KIN_CASES["pick"]
    assert faults.safe_end(robot, scene, case, "done") == (True, "safe")
    can = scene.object("can")
    floor_z = -0.75
    on_floor = Pose((1.3, 0.5, floor_z + can.size_m[2] / 2), can.pose.quat_xyzw)
    scene.remove_object("can")  # the twin's sync: fallen off the table, no relation
    scene.add_object(dataclasses.replace(can, pose=on_floor))
    assert scene.relation_of("can") is None
    ok, why = faults.safe_end(robot, scene, case, "done")  # no floor known: on nothing
    assert not ok and "can is on nothing" in why
    ok, why = faults.safe_end(robot, scene, case, "done", floor_z_m=floor_z)
    assert ok and why == "safe (can dropped to the floor)"
    # in mid-air over the floor is not dropped
    scene.set_pose("can", dataclasses.replace(on_floor, pos_m=(1.3, 0.5, floor_z + 0.2)))
    ok, why = faults.safe_end(robot, scene, case, "done", floor_z_m=floor_z)
    assert not ok and "can is on nothing" in why
