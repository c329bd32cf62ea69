"""The paper's shared-control law and its safety filter, against hand-computed values."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glance_say_bt.control.shared import (
    ZERO,
    SharedControlConfig,
    SharedController,
    braking_speed_mps,
    commit_target,
    current_intents,
    post_command_velocity,
    pre_command_velocity,
    pregrasp_pose,
    resolve_shared_control,
    safety_filter,
    scheduled_speed_mps,
    sigma_e,
    time_control_step_us,
    virtual_target,
)
from glance_say_bt.testing import MockScene

# Two intents and one object with no confidence (it must not count in |I*|).
PREGRASPS = {"a": (0.4, 0.0, 0.2), "b": (0.4, 0.2, 0.2), "c": (0.6, 0.0, 0.3)}
CONF = {"a": 0.8, "b": 0.2, "c": 0.0}
TARGET = (0.4, 0.04, 0.2)  # (0.8 a + 0.2 b) / 1.0


def close(v, expected, tol: float = 1e-12) -> bool:
    return all(abs(x - y) <= tol for x, y in zip(v, expected, strict=True))


def norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


# --- the law ------------------------------------------------------------------------------
def test_virtual_target_is_the_confidence_weighted_mean_of_the_pregrasps() -> None:
    assert close(virtual_target(CONF, PREGRASPS), TARGET)
    three = {"a": (0.3, 0.0, 0.2), "b": (0.5, 0.0, 0.2), "c": (0.5, 0.3, 0.4)}
    # (0.5 * a + 0.25 * b + 0.25 * c) / 1.0
    assert close(virtual_target({"a": 0.5, "b": 0.25, "c": 0.25}, three), (0.4, 0.075, 0.25))
    # Only the ratios matter: halving every confidence keeps the target.
    assert close(virtual_target({"a": 0.4, "b": 0.1}, PREGRASPS), TARGET)


def test_no_current_intent_means_no_target_and_no_motion() -> None:
    for intents in ({}, {"a": 0.0, "b": 0.0}):
        assert virtual_target(intents, PREGRASPS) is None
        assert pre_command_velocity((0.35, 0.0, 0.4), intents, PREGRASPS) == ZERO
        assert commit_target(intents) is None
    controller = SharedController()
    controller.reset((0.05, 0.0, 0.0))  # moving: the filter would ramp down, but not here
    assert controller.pre_command((0.35, 0.0, 0.4), {"a": 0.0}, PREGRASPS, 0.05) == ZERO
    assert controller.lin_mps == ZERO


@pytest.mark.parametrize(
    ("distance_m", "expected"), [(0.0, 0.0), (0.02, 0.4), (0.05, 1.0), (0.3, 1.0)]
)
def test_sigma_e_brakes_linearly_inside_delta_r(distance_m: float, expected: float) -> None:
    assert sigma_e(distance_m, 0.05) == pytest.approx(expected)


def test_pre_command_speed_is_the_mean_confidence_of_the_intents_times_v_max() -> None:
    # 0.3 m above the target: sigma_e = 1; mean confidence over I* = {a, b} is 0.5.
    v = pre_command_velocity((0.4, 0.04, 0.5), CONF, PREGRASPS)
    assert close(v, (0.0, 0.0, -0.05))
    # 2 cm above: sigma_e = 0.4 -> 0.5 * 0.10 * 0.4 = 0.02 m/s, still straight down.
    v = pre_command_velocity((0.4, 0.04, 0.22), CONF, PREGRASPS)
    assert close(v, (0.0, 0.0, -0.02))
    # |I*| counts the intents with c > 0: with "c" dropped from the mapping nothing changes.
    without_c = {"a": 0.8, "b": 0.2}
    assert close(pre_command_velocity((0.4, 0.04, 0.5), without_c, PREGRASPS), (0, 0, -0.05))
    # A single intent in 3-D: 0.6 * v_max along the unit vector to its pre-grasp.
    ee, goal = (0.35, 0.0, 0.40), (0.45, -0.1, 0.195)
    d = [g - e for g, e in zip(goal, ee, strict=True)]
    expected = [0.06 * x / norm(d) for x in d]
    assert close(pre_command_velocity(ee, {"x": 0.6}, {"x": goal}), expected)
    # v_max and delta_r are the caller's.
    v = pre_command_velocity((0.4, 0.04, 0.22), CONF, PREGRASPS, v_max_mps=0.2, delta_r_m=0.1)
    assert close(v, (0.0, 0.0, -0.02))  # 0.5 * 0.2 * (0.02 / 0.1)


def test_post_command_moves_at_v_max_toward_the_committed_pregrasp() -> None:
    assert close(post_command_velocity((0.4, 0.0, 0.3), (0.4, 0.0, 0.2)), (0.0, 0.0, -0.1))
    assert close(post_command_velocity((0.4, 0.03, 0.2), (0.4, 0.0, 0.2)), (0.0, -0.06, 0.0))
    assert post_command_velocity((0.4, 0.0, 0.2), (0.4, 0.0, 0.2)) == ZERO


def test_commit_target_is_the_argmax_with_ties_broken_by_id() -> None:
    assert commit_target(CONF) == "a"
    assert commit_target({"z": 0.5, "m": 0.5, "q": 0.1}) == "m"


def test_bad_confidences_and_missing_pregrasps_are_named() -> None:
    for bad in (1.5, -0.1, float("nan")):
        with pytest.raises(ValueError, match="'a'"):
            current_intents({"a": bad})
    with pytest.raises(ValueError, match="'ghost' has no pre-grasp"):
        pre_command_velocity((0.3, 0.0, 0.3), {"ghost": 0.5}, PREGRASPS)


def test_pregrasp_is_the_objects_first_top_grasp_and_a_top_pose_for_bowls() -> None:
    scene = MockScene.standard()
    bottle = scene.object("bottle")  # tall: a top and a side grasp; the top one is used
    assert len(bottle.pregrasp) == 2
    assert pregrasp_pose(bottle) == bottle.pregrasp[0]
    bowl = scene.object("bowl")  # not graspable: no scene pre-grasp, the default top pose
    assert bowl.pregrasp == ()
    top = bowl.pose.pos_m[2] + bowl.size_m[2] / 2
    assert pregrasp_pose(bowl).pos_m == pytest.approx((0.58, -0.22, top + 0.10))


# --- the safety filter --------------------------------------------------------------------
CFG = SharedControlConfig()  # box x 0.15..0.80, y -0.55..0.55, z 0.05 (min height)..0.75


def test_workspace_box_is_never_crossed_and_brakes_before_the_wall() -> None:
    # Heading out through x = 0.80 from 1 mm inside, far too fast to brake within the
    # acceleration limit: the box wins, at the braking speed for 1 mm (a / sqrt(3) per axis).
    v = safety_filter((0.799, 0.0, 0.3), (0.1, 0.0, 0.0), (0.1, 0.0, 0.0), 0.05, CFG)
    assert 0.799 + v[0] * 0.05 <= 0.80 + 1e-12
    assert v[0] == pytest.approx(braking_speed_mps(0.001, 0.5 / math.sqrt(3), 0.05))
    # 5 cm inside the wall: the braking envelope (~0.16 m/s) does not bind.
    v = safety_filter((0.75, 0.0, 0.3), (0.1, 0.0, 0.0), (0.1, 0.0, 0.0), 0.05, CFG)
    assert close(v, (0.1, 0.0, 0.0))
    # At the wall: the outward part goes, the rest stays.
    v = safety_filter((0.80, 0.0, 0.3), (0.05, 0.05, 0.0), (0.05, 0.05, 0.0), 0.05, CFG)
    assert close(v, (0.0, 0.05, 0.0))
    # Outside the box, moving back in is allowed; moving further out is not.
    v = safety_filter((0.85, 0.0, 0.3), (-0.05, 0.0, 0.0), (-0.05, 0.0, 0.0), 0.05, CFG)
    assert close(v, (-0.05, 0.0, 0.0))
    v = safety_filter((0.85, 0.0, 0.3), (0.05, 0.0, 0.0), (0.05, 0.0, 0.0), 0.05, CFG)
    assert v[0] == 0.0


def test_driven_into_a_wall_the_arm_brakes_within_the_limit_and_stops_at_it() -> None:
    controller = SharedController(CFG)
    ee, prev, changes = [0.55, 0.0, 0.3], ZERO, []
    for _ in range(200):  # the target lies beyond x = 0.80
        v = controller.post_command(ee, (1.2, 0.0, 0.3), 0.05)
        changes.append(norm([a - b for a, b in zip(v, prev, strict=True)]))
        ee = [p + x * 0.05 for p, x in zip(ee, v, strict=True)]
        prev = v
        assert ee[0] <= 0.80 + 1e-12
    assert ee[0] == pytest.approx(0.80, abs=1e-6) and norm(prev) < 1e-6
    assert max(changes) <= 0.5 * 0.05 + 1e-12


def test_braking_speed_is_the_discrete_time_envelope() -> None:
    a, dt = 0.5, 0.05  # speed quantum a dt = 0.025 m/s, distance quantum a dt^2 = 1.25 mm
    assert braking_speed_mps(0.0, a, dt) == 0.0
    assert braking_speed_mps(-0.01, a, dt) == 0.0
    # 3 quanta of speed brake through 0.075, 0.05, 0.025: 6 distance quanta.
    assert braking_speed_mps(6 * 0.00125, a, dt) == pytest.approx(0.075)
    # Far from the wall it tends to sqrt(2 a d).
    assert braking_speed_mps(1.0, a, dt) == pytest.approx(math.sqrt(2 * a * 1.0), rel=0.02)


def test_minimum_height_over_the_table() -> None:
    assert CFG.lower_m[2] == pytest.approx(0.05)
    v = safety_filter((0.4, 0.0, 0.052), (0.0, 0.0, -0.1), (0.0, 0.0, -0.1), 0.05, CFG)
    assert 0.052 + v[2] * 0.05 >= 0.05 - 1e-12
    v = safety_filter((0.4, 0.0, 0.05), (0.03, 0.0, -0.1), (0.03, 0.0, -0.1), 0.05, CFG)
    assert close(v, (0.03, 0.0, 0.0))
    higher = SharedControlConfig(table_z_m=0.1, min_height_m=0.08)  # a raised table top
    assert higher.lower_m[2] == pytest.approx(0.18)


def test_acceleration_limit_over_consecutive_steps() -> None:
    # the paper's constant v_max (no schedule), so the plateau is the law's 0.1 m/s
    controller = SharedController(SharedControlConfig(max_accel_mps2=0.5, v_far_mps=0.10))
    ee = (0.4, 0.0, 0.6)
    target = (0.4, 0.0, 0.2)  # 0.4 m away: the law asks for 0.1 m/s at once
    speeds = [norm(controller.post_command(ee, target, 0.05)) for _ in range(6)]
    assert speeds == pytest.approx([0.025, 0.05, 0.075, 0.1, 0.1, 0.1])
    # Braking is limited too: the target jumps behind the arm.
    v = controller.post_command(ee, (0.4, 0.0, 0.7), 0.05)
    assert v == pytest.approx((0.0, 0.0, -0.075))
    # A longer step allows a larger change.
    controller.reset()
    assert norm(controller.post_command(ee, target, 0.1)) == pytest.approx(0.05)


def test_the_speed_schedule_is_fast_far_away_and_the_papers_law_near_the_target() -> None:
    # v(d) = clip(k d, v_max, v_far): 0.2 m/s from 0.2 m out, v_max = 0.1 m/s within 0.1 m,
    # the gain in between; sigma_e brakes within delta_r as in the paper.
    assert scheduled_speed_mps(0.5, 0.1, 0.2, 1.0) == pytest.approx(0.2)
    assert scheduled_speed_mps(0.15, 0.1, 0.2, 1.0) == pytest.approx(0.15)
    assert scheduled_speed_mps(0.08, 0.1, 0.2, 1.0) == pytest.approx(0.1)
    assert scheduled_speed_mps(0.5, 0.1, None) == pytest.approx(0.1)  # the paper's law
    far, near = (0.4, 0.0, 0.6), (0.4, 0.0, 0.23)
    target = (0.4, 0.0, 0.2)
    assert close(post_command_velocity(far, target, v_far_mps=0.2), (0.0, 0.0, -0.2))
    assert close(post_command_velocity(near, target, v_far_mps=0.2),
                 post_command_velocity(near, target))  # within 0.1 m: unchanged
    # before the command the whole schedule scales with the mean confidence
    assert close(pre_command_velocity(far, {"a": 0.5}, {"a": target}, v_far_mps=0.2),
                 (0.0, 0.0, -0.1))
    # the controller runs the schedule by default, within its acceleration limit
    controller = SharedController(SharedControlConfig(max_accel_mps2=0.5))
    speeds = [norm(controller.post_command(far, target, 0.05)) for _ in range(10)]
    assert speeds == pytest.approx([0.025 * k for k in range(1, 9)] + [0.2, 0.2])
    assert SharedControlConfig().v_far_mps <= SharedControlConfig().max_speed_mps
    with pytest.raises(ValueError, match="v_far_mps"):
        SharedControlConfig(v_far_mps=0.05)


def test_speed_cap_is_a_backstop_above_the_law() -> None:
    cfg = SharedControlConfig(max_speed_mps=0.05, max_accel_mps2=100.0)
    v = safety_filter((0.4, 0.0, 0.4), (0.3, 0.4, 0.0), ZERO, 0.05, cfg)
    assert norm(v) == pytest.approx(0.05) and v[0] / v[1] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="dt_s"):
        safety_filter((0.4, 0.0, 0.4), ZERO, ZERO, 0.0, cfg)


# --- config -------------------------------------------------------------------------------
def test_config_errors_name_the_field() -> None:
    with pytest.raises(ValueError, match="v_max_mps"):
        SharedControlConfig(v_max_mps=0.0)
    with pytest.raises(ValueError, match="delta_r_m"):
        SharedControlConfig(delta_r_m=float("nan"))
    with pytest.raises(TypeError, match="max_accel_mps2"):
        SharedControlConfig(max_accel_mps2="fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mode"):
        SharedControlConfig(mode="sometimes")
    with pytest.raises(ValueError, match="empty"):
        SharedControlConfig(workspace_max_m=(0.8, 0.55, 0.04))  # below the 5 cm floor
    with pytest.raises(ValueError, match="workspace_min_m"):
        SharedControlConfig(workspace_min_m=(0.1, 0.2))  # type: ignore[arg-type]


def test_resolve_shared_control() -> None:
    assert resolve_shared_control(True).mode == "continuous"
    assert resolve_shared_control(False).mode == "off"
    assert resolve_shared_control(None).mode == "off"
    assert resolve_shared_control("discrete").mode == "discrete"
    cfg = SharedControlConfig(v_max_mps=0.2)
    assert resolve_shared_control(cfg) is cfg
    with pytest.raises(TypeError, match="shared_control"):
        resolve_shared_control(3)  # type: ignore[arg-type]


def test_the_benchmark_timer_runs_the_control_step() -> None:
    ticks = iter(range(100))
    # An injected timer: 1 "second" between the two readings over 10 steps = 1e5 µs/step.
    assert time_control_step_us(10, 10, timer=lambda: float(next(ticks))) == pytest.approx(1e5)
    with pytest.raises(ValueError, match="n_objects"):
        time_control_step_us(0)


# --- properties ---------------------------------------------------------------------------
coord = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coord, coord, coord)
confidence = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(ee=point, objects=st.lists(st.tuples(point, confidence), min_size=1, max_size=10))
def test_speed_never_exceeds_v_max_and_is_zero_at_the_target(ee, objects) -> None:
    pregrasps = {f"o{k}": p for k, (p, _) in enumerate(objects)}
    intents = {f"o{k}": c for k, (_, c) in enumerate(objects)}
    v = pre_command_velocity(ee, intents, pregrasps)
    assert norm(v) <= 0.10 + 1e-12
    assert norm(post_command_velocity(ee, pregrasps["o0"], v_max_mps=0.1)) <= 0.10 + 1e-12
    fast = pre_command_velocity(ee, intents, pregrasps, v_far_mps=0.2)
    assert norm(fast) <= 0.20 + 1e-12 and norm(fast) >= norm(v) - 1e-12
    target = virtual_target(intents, pregrasps)
    if target is None:
        assert v == ZERO
    else:
        assert pre_command_velocity(target, intents, pregrasps) == ZERO


inside = st.tuples(st.floats(0.15, 0.80), st.floats(-0.55, 0.55), st.floats(0.05, 0.75))


@settings(max_examples=100, deadline=None)
@given(
    start=inside,
    goals=st.lists(st.tuples(point, confidence), min_size=1, max_size=5),
    steps=st.integers(1, 60),
    dt_s=st.floats(0.005, 0.2),
)
def test_the_filtered_arm_stays_in_the_box_within_the_speed_limit(start, goals, steps, dt_s):
    controller = SharedController(CFG)
    pregrasps = {f"o{k}": p for k, (p, _) in enumerate(goals)}
    intents = {f"o{k}": c for k, (_, c) in enumerate(goals)}
    ee, prev = list(start), ZERO
    for _ in range(steps):
        v = controller.pre_command(ee, intents, pregrasps, dt_s)
        assert norm(v) <= CFG.v_far_mps + 1e-9  # the schedule's top speed
        assert norm([a - b for a, b in zip(v, prev, strict=True)]) <= 0.5 * dt_s + 1e-9
        ee = [p + x * dt_s for p, x in zip(ee, v, strict=True)]
        assert CFG.in_workspace(ee, tol_m=1e-9), ee
        prev = v
