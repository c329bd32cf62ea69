"""Task suites as data: the shipped suites load and resolve, bad files fail naming the file
and field, and step end conditions are judged from the physics state."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from glance_say_bt.harness.tasks import (
    TaskFileError,
    judge_step,
    load_tasks,
    snapshot_poses,
    task_suites,
)
from glance_say_bt.sim.objects import SPHERE_RADIUS_M
from glance_say_bt.sim.scene_file import SceneSpec
from glance_say_bt.sim.world import SimWorld
from glance_say_bt.spatial import Pose


# --- shipped suites ----------------------------------------------------------------------
def test_the_five_suites_ship() -> None:
    assert task_suites() == ["s3", "s3_gaze", "s4", "s4_gaze", "s4_grid"]


@pytest.mark.parametrize("name", ["s3", "s4", "s4_grid", "s3_gaze", "s4_gaze"])
def test_every_task_resolves_for_seeds_0_to_4(name: str) -> None:
    suite = load_tasks(name)
    assert suite.name == name and suite.tasks
    for task in suite.tasks:
        assert task.steps
        for seed in range(5):
            spec = task.scene_spec(seed)
            ids = {*spec.ids, "table"}
            for step in task.steps:
                assert step.say and step.expect
                assert set(step.glance) <= ids, (task.id, step.glance)


def test_s3_layouts_change_with_the_seed() -> None:
    task = load_tasks("s3").task("pour_put_swap")
    a, b = task.scene_spec(0), task.scene_spec(1)
    assert a.object("cup").pose != b.object("cup").pose
    assert task.scene_spec(3) == task.scene_spec(3)


def test_s3_has_sequences_of_two_or_three_steps_of_each_action() -> None:
    suite = load_tasks("s3")
    assert all(2 <= len(t.steps) <= 3 for t in suite.tasks)
    kinds = {c.relation for t in suite.tasks for s in t.steps for c in s.expect}
    assert {"in", "on", "held", "swapped"} <= kinds


def test_s4_grid_has_one_task_per_cell_of_look_alike_blocks() -> None:
    suite = load_tasks("s4_grid")
    targets = sorted(t.steps[0].target for t in suite.tasks)
    spec = suite.tasks[0].scene_spec(0)
    assert targets == sorted(spec.ids) and len(targets) == 9
    assert len({(o.cls.name, o.colour) for o in spec.objects}) == 1
    assert all(t.steps[0].expect[0].relation == "held" for t in suite.tasks)


def test_deictic_steps_carry_a_destination() -> None:
    step = load_tasks("s3").task("pick_put_there").steps[1]
    assert step.say == "put it there"
    assert (step.target, step.destination) == ("block", "plate")


# --- validation --------------------------------------------------------------------------
GOOD_STEP = "{say: pick up the cup, glance: cup, expect: [{held: cup}]}"


def _write(tmp_path: Path, text: str, name: str = "mine.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _suite(step: str = GOOD_STEP, task_extra: str = "", top_extra: str = "") -> str:
    return (f"{top_extra}tasks:\n  - id: t1\n    scene: demo\n{task_extra}"
            f"    steps:\n      - {step}\n")


def test_a_hand_written_suite_loads(tmp_path: Path) -> None:
    suite = load_tasks(_write(tmp_path, _suite()))
    assert suite.name == "mine" and suite.tasks[0].steps[0].target == "cup"


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        (_suite(top_extra="colour: red\n"), ["mine.yaml", "suite", "unknown key", "colour"]),
        (_suite(task_extra="    speed: 3\n"), ["mine.yaml", "tasks[0] ('t1')", "speed"]),
        (_suite("{say: hi, glance: cup, expect: [{held: cup}], wait: 1}"),
         ["steps[0]", "unknown key", "wait"]),
        (_suite("{say: pick it, glance: teapot, expect: [{held: cup}]}"),
         ["steps[0]", "'glance'", "teapot"]),
        (_suite("{say: pick it, glance: cup, expect: [{held: teapot}]}"),
         ["steps[0]: expect[0]", "'held'", "teapot"]),
        (_suite("{say: pour, glance: cup, expect: [{in: [beads(cup), vase]}]}"),
         ["expect[0]", "'in'", "vase"]),
        (_suite("{say: pick it, glance: cup, expect: [{onn: [cup, plate]}]}"),
         ["expect[0]", "unknown relation 'onn'"]),
        (_suite("{say: put, glance: cup, expect: [{in: [cup, plate]}]}"),
         ["expect[0]", "'plate' is not a container"]),
        (_suite("{say: pour, glance: cup, expect: [{in: [beads(cup), bowl], share: 2}]}"),
         ["expect[0]", "'share'"]),
        (_suite("{say: pour, glance: cup, expect: [{condition: 'onn(cup, bowl)'}]}"),
         ["expect[0]", "'condition'", "unknown predicate"]),
        (_suite("{say: pour, glance: cup, expect: [{condition: 'on(cup, vase)'}]}"),
         ["expect[0]", "'condition'", "vase"]),
        (_suite("{say: pick it, glance: cup, expect: []}"), ["steps[0]", "'expect'"]),
        (_suite("{say: '', glance: cup, expect: [{held: cup}]}"), ["steps[0]", "'say'"]),
        (_suite("{say: swap, glance: cup, expect: [{swapped: [cup, cup]}]}"),
         ["expect[0]", "'swapped'"]),
        ("tasks:\n  - id: t1\n    scene: demo\n    steps: []\n",
         ["mine.yaml", "tasks[0] ('t1')", "'steps' must be a non-empty list"]),
        ("tasks:\n  - id: t1\n    scene: demo\n    seed: -1\n    steps:\n      - " + GOOD_STEP,
         ["tasks[0] ('t1')", "'seed' must be an integer >= 0", "-1"]),
        ("tasks:\n  - id: t1\n    scene: demo\n    seed: many\n    steps:\n      - "
         + GOOD_STEP, ["tasks[0] ('t1')", "'seed'", "many"]),
        ("tasks:\n  - id: t1\n    scene: teahouse\n    steps:\n      - " + GOOD_STEP,
         ["tasks[0] ('t1')", "'scene'", "teahouse"]),
        ("tasks: []\n", ["mine.yaml", "tasks", "non-empty"]),
        ("- just\n- a list\n", ["mine.yaml", "mapping"]),
        ("tasks: [a, [b\n", ["mine.yaml", "not valid YAML"]),
        (_suite() + "  - id: t1\n    scene: demo\n    steps:\n      - " + GOOD_STEP,
         ["tasks[1] ('t1')", "duplicate id"]),
    ],
)
def test_bad_files_name_the_file_and_field(tmp_path: Path, text: str,
                                           needles: list[str]) -> None:
    with pytest.raises(TaskFileError) as info:
        load_tasks(_write(tmp_path, text))
    message = str(info.value)
    for needle in needles:
        assert needle in message, (needle, message)


def test_unknown_suites_and_files(tmp_path: Path) -> None:
    with pytest.raises(TaskFileError, match=r"no task suite called 's9'.*s3"):
        load_tasks("s9")
    with pytest.raises(TaskFileError, match="no such task file"):
        load_tasks(tmp_path / "absent.yaml")
    with pytest.raises(TaskFileError, match="ends in one of"):
        load_tasks(_write(tmp_path, _suite(), "mine.txt"))


def test_a_scene_file_beside_the_task_file(tmp_path: Path) -> None:
    _write(tmp_path, "objects:\n  - {id: mug, class: mug, at: [0.5, 0.0]}\n", "room.yaml")
    text = ("tasks:\n  - id: t1\n    scene: room.yaml\n    steps:\n"
            "      - {say: pick up the mug, glance: mug, expect: [{held: mug}]}\n")
    suite = load_tasks(_write(tmp_path, text))
    assert suite.tasks[0].scene_spec().ids == ("mug",)
    bad = text.replace("held: mug", "held: cup")
    with pytest.raises(TaskFileError, match=r"mine\.yaml.*'held'.*'cup'"):
        load_tasks(_write(tmp_path, bad))


# --- judging from the physics ------------------------------------------------------------
def _settled(task_scene: Callable[[int], SceneSpec], seed: int = 0) -> SimWorld:
    world = SimWorld(task_scene(seed))
    world.settle(1.0)
    return world


def _pour_by_hand(world: SimWorld, source: str, target: str) -> None:
    """Teleport the beads that started in ``source`` into ``target``'s cavity."""
    cls = world.scene_spec.object(target).cls
    assert cls.cavity is not None
    beads = world.sphere_bodies(source)
    slots = cls.cavity.sphere_slots(len(beads), SPHERE_RADIUS_M)
    pose = world.body_pose(target)
    for bead, slot in zip(beads, slots, strict=True):
        world.set_object_pose(bead, Pose(pose.apply(slot), (0.0, 0.0, 0.0, 1.0)))
    world.settle(1.0)


def _top_z(world: SimWorld, obj_id: str) -> float:
    return world.body_pose(obj_id).pos_m[2] + world.scene_spec.object(obj_id).cls.half_height_m


def test_s3_sequence_judged_from_the_physics() -> None:
    task = load_tasks("s3").task("pour_put_swap")
    world = _settled(task.scene_spec)
    pour, put, swap = task.steps
    start = snapshot_poses(world)
    for step, words in ((pour, "0/6 in bowl"), (put, "cup is on table"),
                        (swap, "from where bottle stood")):
        ok, why = judge_step(step, world, None, start)
        assert not ok and words in why, why

    _pour_by_hand(world, "cup", "bowl")
    ok, why = judge_step(pour, world, None, start)
    assert ok, why
    assert "6/6 in bowl" in why

    start = snapshot_poses(world)
    plate = world.body_pose("plate").pos_m
    cup_half = world.scene_spec.object("cup").cls.half_height_m
    world.set_object_pose("cup", Pose.from_xyz_yaw(plate[0], plate[1],
                                                   _top_z(world, "plate") + cup_half))
    world.settle(1.0)
    ok, why = judge_step(put, world, None, start)
    assert ok, why
    ok, why = judge_step(put, world, "cup", start)  # held: not on the plate
    assert not ok and "cup is held" in why, why

    start = snapshot_poses(world)
    can, bottle = start["can"].pos_m, start["bottle"].pos_m
    world.set_object_pose("can", Pose.from_xyz_yaw(bottle[0], bottle[1], can[2]), carry=False)
    world.set_object_pose("bottle", Pose.from_xyz_yaw(can[0], can[1], bottle[2]), carry=False)
    world.settle(1.0)
    ok, why = judge_step(swap, world, None, start)
    assert ok, why
    ok, why = judge_step(swap, world, None, snapshot_poses(world))  # measured from now
    assert not ok, why


def test_s4_grid_grasp_judged_by_what_is_held() -> None:
    task = load_tasks("s4_grid").task("grasp_r2c3")
    world = _settled(task.scene_spec)
    step = task.steps[0]
    start = snapshot_poses(world)
    ok, why = judge_step(step, world, None, start)
    assert not ok and "the gripper holds nothing" in why, why
    ok, why = judge_step(step, world, "block_r2c2", start)
    assert not ok and "holds block_r2c2" in why, why
    pos = world.body_pose("block_r2c3").pos_m
    world.set_object_pose("block_r2c3", Pose.from_xyz_yaw(pos[0], pos[1], pos[2] + 0.15))
    ok, why = judge_step(step, world, "block_r2c3", start)
    assert ok, why
    assert world.relations("block_r2c3")["block_r2c3"] == ("held", "gripper")


def test_s4_condition_text_is_judged_on_the_scene_graph() -> None:
    task = load_tasks("s4").task("pour_cup_under_box")
    world = _settled(task.scene_spec)
    step = task.steps[0]
    start = snapshot_poses(world)
    ok, why = judge_step(step, world, None, start)
    assert not ok and "0/6 in bowl" in why and "not on(box, cup): no" in why, why
    _pour_by_hand(world, "cup", "bowl")
    ok, why = judge_step(step, world, None, start)
    assert not ok and "not on(box, cup): no" in why, why  # the box still lies on the cup
    box_half = world.scene_spec.object("box").cls.half_height_m
    world.set_object_pose("box", Pose.from_xyz_yaw(0.62, -0.25, box_half + 0.002))
    world.settle(1.0)
    ok, why = judge_step(step, world, None, start)
    assert ok, why


def test_globs_and_condition_text_on_a_hand_written_suite(tmp_path: Path) -> None:
    step = ("{say: leave it, glance: cup, expect: [{in: [bead_*, cup], share: 0.5}, "
            "{condition: \"on('cup', table) | in(cup, bowl)\"}, {hand_empty: true}]}")
    suite = load_tasks(_write(tmp_path, _suite(step)))
    world = _settled(suite.tasks[0].scene_spec)
    ok, why = judge_step(suite.tasks[0].steps[0], world, None, snapshot_poses(world))
    assert ok and "8/8 in cup" in why, why
    ok, why = judge_step(suite.tasks[0].steps[0], world, "cup", snapshot_poses(world))
    assert not ok and "hand_empty(): no, the gripper holds cup" in why, why
    with pytest.raises(TaskFileError, match=r"expect\[0\].*'in'.*'vase_\*'"):
        load_tasks(_write(tmp_path, _suite(step.replace("bead_*", "vase_*"))))


def test_a_world_of_another_scene_is_judged_not_ok_not_crashed() -> None:
    step = load_tasks("s4_grid").tasks[0].steps[0]
    other = load_tasks("s3").task("pour_put_swap")
    world = _settled(other.scene_spec)
    ok, why = judge_step(other.steps[2], SimWorld("grid"), None, snapshot_poses(world))
    assert not ok and "cannot judge" in why, why
    ok, why = judge_step(step, world, None, {})
    assert not ok and "holds nothing" in why, why
