"""The scripted interactions performed by the MuJoCo Panda, judged from the physics state,
and ``glance-say demo`` on the simulated world (frames, GIF, plot, report)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from rich.console import Console

from glance_say_bt.cli import main
from glance_say_bt.harness import scenarios
from glance_say_bt.sim.twin import make_twin


@pytest.mark.parametrize(
    ("sim_scene", "mock"),
    [("standard", "standard"), ("cup_under_box", "cup_under_box")],
)
def test_sim_scene_files_mirror_the_mock_scenes(sim_scene: str, mock: str) -> None:
    from glance_say_bt.testing import MockScene

    expected = getattr(MockScene, mock)()
    twin = make_twin(sim_scene, settle_s=scenarios.SIM_SETTLE_S)
    got = twin.scene
    solid = sorted(o.id for o in expected.objects() if o.label != "bead")
    assert sorted(o.id for o in got.objects() if o.label != "bead") == solid
    for obj_id in solid:
        assert got.object(obj_id).label == expected.object(obj_id).label
        # physics read back the intended relation (the box really rests on the cup)
        assert got.relation_of(obj_id) == expected.relation_of(obj_id), obj_id
        dx, dy = np.subtract(got.object(obj_id).pose.pos_m, expected.object(obj_id).pose.pos_m)[:2]
        assert np.hypot(dx, dy) < 0.005, obj_id
    beads = [o.id for o in expected.objects() if o.label == "bead"]
    sim_beads = [o.id for o in got.objects() if o.label == "bead"]
    assert len(sim_beads) >= len(beads)
    assert all(got.relation_of(b) == ("in", "cup") for b in sim_beads)


def test_start_checks_the_world_and_its_scene() -> None:
    with pytest.raises(ValueError, match="unknown world 'mars'; choose from"):
        scenarios.start("clarify", world="mars")
    with pytest.raises(TypeError, match="scene must be a scene file name or path"):
        scenarios.start("clarify", world="sim", scene=scenarios.SCENARIOS["clarify"].build_scene())
    with pytest.raises(TypeError, match="scene must be a SceneGraph"):
        scenarios.start("clarify", world="kinematic", scene="standard")
    with pytest.raises(ValueError, match="needs world='sim'"):
        scenarios.start("clarify", world="kinematic", perception="perceived")
    with pytest.raises(ValueError, match="unknown perception"):
        scenarios.start("clarify", world="sim", perception="psychic")


def test_sim_judges_allow_for_resting_objects_creeping() -> None:
    sim, kin = scenarios.TOLERANCES["sim"], scenarios.TOLERANCES["kinematic"]
    assert kin.untouched_m < 1e-5 < sim.untouched_m <= 0.01
    assert sim.pour_fraction == 0.8 and kin.pour_fraction == 1.0  # issue 4's pour bar


@pytest.mark.slow
def test_second_choice_picks_the_cup_physically() -> None:
    run, ok, why = scenarios.run("second-choice", world="sim")
    assert ok, why
    said = [text for _, text in run.dialogue.said]
    assert said[:2] == ["Shall I pick up the mug?", "Shall I pick up the cup?"]
    twin = run.twin
    assert twin is not None
    # read from the physics, not the tree: the fingers' contacts hold the cup off the table
    assert twin.robot.holding() == "cup"
    start_cup_z = run.initial_scene.object("cup").pose.pos_m[2]
    assert twin.world.body_pose("cup").pos_m[2] > start_cup_z + 0.2
    assert twin.world.relations(held=None)["cup"] is None  # nothing under it but the hand
    mug = twin.world.body_pose("mug").pos_m
    assert np.linalg.norm(np.subtract(mug, run.initial_scene.object("mug").pose.pos_m)) < 0.005
    assert run.command_s == pytest.approx(2.0, abs=0.06)
    assert run.command_s < run.outcome_s <= run.end_s
    # shared control drifted toward the looked-at objects before the command
    assert run.command_distance_m < run.trace[0].distance_m - 0.05


@pytest.mark.slow
def test_the_default_demo_pours_physically() -> None:
    """``glance-say demo``'s default: box off the cup, the beads poured into the bowl."""
    run, ok, why = scenarios.run("pour", world="sim")
    assert ok, why
    twin = run.twin
    assert twin is not None
    beads = twin.world.sphere_bodies("cup")
    assert twin.world.spheres_in("bowl") >= 0.8 * len(beads) > 0  # counted from the physics
    assert twin.world.relations(held=None)["box"] == ("on", "table")
    assert run.outcome_s - run.command_s < scenarios.SCENARIOS["pour"].sim_max_time_s
    if scenarios.resolve_perception(None, "sim")[0] == "perceived":  # the sim's default
        assert run.workspace is not None and run.workspace.truth_check["missed"] == []


@pytest.mark.slow
def test_stop_lands_while_the_box_is_carried() -> None:
    run, ok, why = scenarios.run("stop", world="sim")
    assert ok, why
    ((t_stop, text),) = run.fired
    assert text == "stop" and run.held_at_stop == "box"
    assert run.command_s < t_stop < run.outcome_s
    twin = run.twin
    assert twin is not None and twin.robot.holding() is None
    relations = twin.world.relations(held=None)
    assert relations["box"] is not None  # set down, not dropped to the floor
    assert all(relations[b] == ("in", "cup") for b in twin.world.sphere_ids)  # nothing poured


@pytest.mark.slow
def test_cameras_leave_the_physics_alone() -> None:
    traces = []
    for cameras in (False, True):
        run, ok, why = scenarios.run("decline", world="sim", cameras=cameras,
                                     perception="given")
        assert ok, why
        traces.append(np.array([s.tcp_m for s in run.trace]))
    assert traces[0].shape == traces[1].shape and np.array_equal(traces[0], traces[1])


@pytest.mark.slow
def test_cli_demo_in_the_sim_without_frames(tmp_path, capsys) -> None:
    argv = ["demo", "--world", "sim", "--fast", "--no-frames", "--scenario", "clarify",
            "--out", str(tmp_path), "--log", str(tmp_path / "demo.jsonl")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "demo succeeded" in out and "judged from the physics state" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["success"] is True and report["world"] == "sim" and report["outcome"] == "done"
    assert report["frames"] == 0 and not (tmp_path / "frames").exists()
    assert not (tmp_path / "demo.gif").exists()
    assert report["durations"]["task_s"] > 0 and report["sim_s"] > report["durations"]["task_s"]
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "demo.jsonl").is_file()


@pytest.mark.slow
def test_demo_writes_frames_and_a_gif(tmp_path) -> None:
    from PIL import Image

    from glance_say_bt.harness.demo import DemoConfig, run_demo
    from glance_say_bt.sim.gl import rendering_available

    available, why = rendering_available()
    if not available:
        pytest.skip(f"headless rendering unavailable: {why}")
    console = Console(file=io.StringIO(), width=140)
    result = run_demo(
        "decline",
        DemoConfig(world="sim", out_dir=tmp_path, frame_every=20, camera="both"),
        console=console,
    )
    assert result.ok, result.why
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(frames) == result.frames >= 3
    assert result.files["GIF"] == tmp_path / "demo.gif"
    with Image.open(tmp_path / "demo.gif") as gif:
        assert gif.n_frames == len(frames)
        assert gif.size == Image.open(frames[0]).size
    with Image.open(frames[-1]) as last:
        pixels = np.asarray(last.convert("RGB"))
    assert pixels.std() > 10  # a rendered scene, not a blank image
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["frames"] == len(frames)
    # the sim demo runs on perceived objects: the wrist camera found every object, and the
    # alignment mapped every ego track to the object it shows (the rendered detector's
    # track keys are the true ids, so a wrong alignment would show here)
    seen = report["perception"]
    assert seen["missed"] == [] and seen["extra"] == [], seen
    assert max(e["centroid_m"] for e in seen["errors"].values()) < 0.02, seen["errors"]
    assert seen["alignment"]["status"] == "ok", seen["alignment"]
    assert seen["track_objects"] and all(k == v for k, v in seen["track_objects"].items())
