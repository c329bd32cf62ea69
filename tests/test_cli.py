"""The command line explains itself and reports bad input without a traceback."""

from __future__ import annotations

import json

import pytest

from glance_say_bt.cli import build_parser, main


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["demo"],
        ["bench"],
        ["bench", "intent"],
        ["bench", "tick"],
        ["bench", "primitives"],
        ["bench", "control"],
        ["bench", "tasks"],
        ["bench", "faults"],
        ["bench", "soak"],
        ["train"],
        ["train", "lstm"],
    ],
)
def test_every_subcommand_has_help(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*argv, "--help"])
    assert exc.value.code == 0
    assert "usage: glance-say" in capsys.readouterr().out


def test_no_command_prints_help(capsys) -> None:
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_bad_seed_count_is_a_clear_error(capsys, tmp_path) -> None:
    assert main(["bench", "intent", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().out


def test_unknown_method_is_a_clear_error(capsys, tmp_path) -> None:
    assert main(["bench", "intent", "--quick", "--methods", "magic", "--out", str(tmp_path)]) == 2
    assert "unknown method(s) ['magic']" in capsys.readouterr().out


def test_missing_oracle_is_a_clear_error(capsys, tmp_path) -> None:
    code = main(
        [
            "bench",
            "intent",
            "--speed",
            "--quick",
            "--oracle",
            str(tmp_path / "nope.py"),
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2
    assert "loop oracle not found" in capsys.readouterr().out


def test_speed_bench_writes_json(tmp_path) -> None:
    assert main(["bench", "intent", "--speed", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "intent_speed.json").read_text())
    assert [r["n_objects"] for r in data["rows"]] == [10, 100]
    assert all(r["vectorised_us"] > 0 and r["loop_us"] > 0 for r in data["rows"])


def _kinematic_demo(tmp_path, *more: str) -> list[str]:
    """A demo on the kinematic world writing into tmp_path (the sim's are in test_sim_demo)."""
    log = str(tmp_path / "demo.jsonl")
    return ["demo", "--world", "kinematic", "--fast", "--out", str(tmp_path), "--log", log, *more]


def test_demo_runs_to_a_successful_end(capsys, tmp_path) -> None:
    assert main(_kinematic_demo(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "Demo report" in out and "demo succeeded" in out
    # frames need MuJoCo's cameras: the kinematic world says so once and goes on
    assert out.count("no frames:") == 1 and not (tmp_path / "frames").exists()
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["success"] is True and report["world"] == "kinematic"
    assert report["durations"]["command_heard_s"] == pytest.approx(2.0, abs=0.06)
    assert report["durations"]["task_s"] > 0
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"


def test_demo_defaults_to_the_sim_world_with_frames() -> None:
    args = build_parser().parse_args(["demo"])
    assert (args.world, args.frames, args.camera, args.scenario) == ("sim", True, "both", "pour")
    assert str(args.out).endswith("demo")
    args = build_parser().parse_args(["demo", "--no-frames", "--frame-every", "2"])
    assert (args.frames, args.frame_every) == (False, 2)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--frame-every", "0"], "--frame-every must be >= 1"),
        (["--speed", "0"], "--speed must be > 0"),
    ],
)
def test_bad_demo_flags_are_clear_errors(argv, message, capsys, tmp_path) -> None:
    assert main(_kinematic_demo(tmp_path, *argv)) == 2
    assert message in capsys.readouterr().out


def test_unknown_world_is_rejected_by_the_parser(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["demo", "--world", "mars"])
    assert exc.value.code == 2
    assert "invalid choice: 'mars'" in capsys.readouterr().err


def _fake_bench(monkeypatch, name: str) -> list[dict]:
    """Replace glance_say_bt.bench.<name> by a module whose main (or run) records its
    arguments."""
    import sys
    import types

    import glance_say_bt.bench

    calls: list[dict] = []
    fake = types.ModuleType(f"glance_say_bt.bench.{name}")
    fake.main = fake.run = lambda **kwargs: calls.append(kwargs) or {}
    monkeypatch.setitem(sys.modules, fake.__name__, fake)
    monkeypatch.setattr(glance_say_bt.bench, name, fake, raising=False)
    return calls


def test_bench_primitives_passes_its_flags_through(monkeypatch, tmp_path) -> None:
    calls = _fake_bench(monkeypatch, "primitives")
    argv = ["bench", "primitives", "--quick", "--out", str(tmp_path), "--seeds", "3",
            "--primitives", "pick, pour", "--jobs", "2"]
    assert main(argv) == 0
    (kwargs,) = calls
    assert kwargs.pop("console") is not None
    assert kwargs == {"quick": True, "out_dir": tmp_path, "seeds": 3,
                      "primitives": ["pick", "pour"], "jobs": 2}


def test_bench_control_passes_its_flags_through(monkeypatch, tmp_path) -> None:
    calls = _fake_bench(monkeypatch, "control")
    assert main(["bench", "control", "--out", str(tmp_path)]) == 0
    (kwargs,) = calls
    assert kwargs.pop("console") is not None
    assert kwargs == {"quick": False, "out_dir": tmp_path, "seeds": None, "jobs": None}


def test_bench_tasks_passes_its_flags_through(monkeypatch, tmp_path) -> None:
    calls = _fake_bench(monkeypatch, "tasks")
    argv = ["bench", "tasks", "--quick", "--out", str(tmp_path), "--seeds", "3", "--methods",
            "ours, mr_gui", "--jobs", "2", "--full", "--speech", "audio",
            "--perception", "perceived", "--model-latency", "0.5", "--intent", "sticky-glance+",
            "--suite-variant", "gaze", "--confirm", "while-moving", "--ray", "ray://head:10001",
            "--detector", "onnx"]
    assert main(argv) == 0
    (kwargs,) = calls
    assert kwargs.pop("console") is not None
    assert kwargs == {"quick": True, "out_dir": tmp_path, "seeds": 3, "jobs": 2,
                      "methods": ["ours", "mr_gui"], "full": True, "speech": "audio",
                      "perception": "perceived", "model_latency_s": 0.5,
                      "intent": "sticky-glance+", "variant": "gaze",
                      "confirm": "while-moving", "ray_address": "ray://head:10001",
                      "detector": "onnx"}
    calls.clear()
    assert main(["bench", "tasks", "--ray", "--out", str(tmp_path)]) == 0
    assert calls[0]["ray_address"] == "local" and calls[0]["variant"] == "both"
    assert calls[0]["confirm"] == "paper" and calls[0]["detector"] == "rendered"


def test_bench_tasks_rejects_a_negative_model_latency(monkeypatch, capsys) -> None:
    calls = _fake_bench(monkeypatch, "tasks")
    assert main(["bench", "tasks", "--model-latency", "-1"]) == 2
    assert "--model-latency must be >= 0 s, got -1.0" in capsys.readouterr().out and not calls


def test_bench_tasks_rejects_an_unknown_method(capsys, tmp_path) -> None:
    assert main(["bench", "tasks", "--methods", "telepathy", "--out", str(tmp_path)]) == 2
    assert "unknown front-end 'telepathy'" in capsys.readouterr().out


@pytest.mark.parametrize("bench", ["primitives", "control", "tasks"])
@pytest.mark.parametrize(("flag", "value"), [("--seeds", "0"), ("--jobs", "0")])
def test_bench_counts_must_be_positive(bench, flag, value, monkeypatch, capsys) -> None:
    calls = _fake_bench(monkeypatch, bench)
    assert main(["bench", bench, flag, value]) == 2
    assert f"{flag} must be >= 1" in capsys.readouterr().out and not calls


def test_train_lstm_writes_loadable_weights(tmp_path, capsys) -> None:
    from glance_say_bt.intent import Ellipse
    from glance_say_bt.intent.baselines import LSTMIntent

    out = tmp_path / "w.npz"
    argv = ["train", "lstm", "--episodes", "2", "--epochs", "1", "--out", str(out)]
    assert main(argv) == 0
    assert out.is_file() and f"wrote {out}" in capsys.readouterr().out
    est = LSTMIntent(weights_path=out)
    conf = est.update((100.0, 100.0), {"cup": Ellipse(100, 100, 20, 10)})
    assert 0.0 <= conf["cup"] <= 1.0


def test_bench_tick_quick_writes_json_and_plot(tmp_path) -> None:
    assert main(["bench", "tick", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "tick.json").read_text())
    assert data["n_objects"] == 10 and data["n_ticks"] > 100
    assert set(data["outcomes"]) == {"done"}
    assert 0 < data["tick_ms"]["p50"] <= data["tick_ms"]["p99"] <= data["tick_ms"]["max"]
    assert (tmp_path / "tick.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("scenario", ["decline", "stop", "gaze"])
def test_demo_scenarios_end_as_expected(scenario: str, tmp_path, capsys) -> None:
    assert main(_kinematic_demo(tmp_path, "--scenario", scenario)) == 0
    assert "demo succeeded" in capsys.readouterr().out


def test_demo_unknown_scenario_is_a_clear_error(capsys) -> None:
    assert main(["demo", "--fast", "--scenario", "juggle"]) == 2
    assert "unknown scenario 'juggle'" in capsys.readouterr().out


def test_primitives_and_tree_commands(tmp_path, capsys) -> None:
    assert main(["primitives"]) == 0
    out = capsys.readouterr().out
    for name in ("pick", "put", "pour", "swap", "grasp", "push", "move", "rotate"):
        assert name in out
    out_file = tmp_path / "root.txt"
    assert main(["tree", "render", "--root", "-o", str(out_file)]) == 0
    text = out_file.read_text()
    assert "GlanceSay" in text and "SafeStop" in text and "Confirm2" in text
    bad = tmp_path / "bad.xml"
    bad.write_text('<root BTCPP_format="4"><BehaviorTree ID="t"><Nope/></BehaviorTree></root>')
    assert main(["tree", "validate", str(bad)]) == 1
    assert "unknown node 'Nope'" in capsys.readouterr().out


def test_interactive_demo_reads_typed_lines(capsys) -> None:
    import io

    from glance_say_bt.harness.demo import run_interactive

    typed = io.StringIO("pick up the cup\nyes\n")
    assert run_interactive("clarify", stream_in=typed, max_s=60) is True
    out = capsys.readouterr().out
    assert "robot: Shall I pick up the cup?" in out
    assert "ended with the arm at home, holding the cup" in out


def test_the_cli_names_the_renderers_suffixes() -> None:
    """cli/trees.py spells the render suffixes out (importing the renderer would load
    py_trees on every start); they must stay the renderer's."""
    from glance_say_bt.cli.trees import RENDER_SUFFIXES
    from glance_say_bt.trees.render import SUFFIXES

    assert RENDER_SUFFIXES == SUFFIXES
