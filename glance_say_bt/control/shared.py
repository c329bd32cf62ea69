"""The paper's continuous shared control, as pure functions on plain floats.

Why: before the user has said anything, the arm already drifts toward what they are looking
at, so the remaining distance at command time is shorter (the paper's second claim). The law:

* virtual target ``P(t) = Σ_i c_i P_g^i / Σ_i c_i`` over the current intents ``I*``
  (``c_i`` the intent confidence, ``P_g^i`` the position of object ``i``'s pre-grasp pose);
* pre-command ``v_pre = (Σ_i c_i · v_max / |I*|) · σ_e · u`` and ``ω_pre = 0``;
* post-command: commit to ``argmax c``, ``v_post = v_max · σ_e · u`` toward that object's
  pre-grasp position, then align to its pre-grasp orientation (the tree leaf hands the last
  :attr:`SharedControlConfig.align_within_m` and the orientation to a ``move_to``);
* ``σ_e = clip(|P_e − P| / ΔR, 0, 1)``, ``v_max = 0.10 m/s``, ``ΔR = 0.05 m``.

The speed schedule (ours, on top of the paper's law): the paper's ``v_max`` is the speed
*near* the target; far from it the full speed rises with the distance left,
``v(d) = clip(k_far · d, v_max, v_far)`` (:func:`scheduled_speed_mps`; ``k_far`` = 1 /s,
``v_far`` = 0.20 m/s), still times the mean confidence before the command and ``σ_e``
within ``ΔR``. Why: at a constant 0.10 m/s the arm covered only ~30 % of the way before a
quick command (S4-grid: the user speaks ~2 s after the step starts, the intent is there
after ~0.6 s, the way is ~0.5 m), and the commit after it took seconds of the task; the
paper's ≈ 40 % is the reduction it reports, not a law of constant speed. The taper keeps
``v_max`` for the last ~0.10 m (the hand among objects) and the braking inside ``ΔR``
exactly the paper's; a weak or split intent still drifts slowly (the speed scales with the
mean confidence, so two look-alikes at 0.5 each drift at half of it). 0.20 m/s stays under
the filter's 0.25 m/s backstop and far under the Panda's 1.7 m/s Cartesian limit.
``v_far_mps = v_max_mps`` gives the paper's law exactly.

Readings of the paper's symbols (the paper leaves them implicit):

* ``I*`` is every object given with confidence ``c_i > 0`` (zeros are dropped), so
  ``|I*|`` is how many there are and ``Σ c_i / |I*|`` is their *mean* confidence: one
  confident intent drives the arm at nearly ``v_max``, several weak ones slowly. The tree
  passes the estimator's intents (sticky-glance's ``c >= c_min``), not every object it ever
  saw, so a glance in passing does not pull the arm.
* ``u`` is the unit vector from the end effector (TCP) position ``P_e`` toward the target
  ``P`` (``0`` when they coincide), so ``σ_e`` brakes the arm linearly inside ``ΔR``.
* ``P_g^i`` is the object's first pre-grasp pose (:func:`pregrasp_pose`): the top grasp,
  the approach every primitive starts from, so the arm commits to where the plan begins.

The safety filter (:func:`safety_filter`) sits between the law and the robot: a speed cap,
an acceleration limit (the commanded twist changes by at most ``a_max · dt`` per control
step), and a workspace box whose floor is a minimum TCP height over the table; the arm
brakes within the acceleration limit before a wall and stops at it, never across. With no
current intent the output is exactly zero (the robot's own brake takes it from there).
Everything is plain floats: one control step for ten objects costs a few µs
(:func:`time_control_step_us`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from glance_say_bt.spatial import Pose
from glance_say_bt.topology.pregrasps import default_pregrasps
from glance_say_bt.topology.scene_graph import SceneObject

Vec3 = tuple[float, float, float]
ZERO: Vec3 = (0.0, 0.0, 0.0)
MODES = ("continuous", "discrete", "off")
"""``continuous``: the paper (drift before the command, commit after it); ``discrete``: the
arm waits for the command, then commits with the same law (a FAM-HRI-like trigger);
``off``: no shared control, the arm hovers over the offered object with a plain ``move_to``."""

V_MAX_MPS = 0.10
DELTA_R_M = 0.05
V_FAR_MPS = 0.20  # the schedule's top speed, far from the target
FAR_GAIN_PER_S = 1.0  # ... reached where the target is v_far / k_far = 0.20 m away
_AXIS_SHARE = 1.0 / math.sqrt(3.0)  # of the acceleration budget, for braking at each wall


def _check_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"SharedControlConfig.{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"SharedControlConfig.{name} must be finite and > 0, got {value!r}")
    return float(value)


def _check_vec3(where: str, values: Sequence[float]) -> Vec3:
    try:
        x, y, z = (float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be 3 numbers, got {values!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"{where} must be 3 finite numbers, got {values!r}")
    return (x, y, z)


@dataclass(frozen=True)
class SharedControlConfig:
    """The law's constants (the paper's defaults) and the safety filter's limits, SI units.

    The workspace box is in the world frame (robot base at the origin, the table's top at
    ``table_z_m``); the TCP also keeps ``min_height_m`` above the table, so the box's
    effective floor is ``max(workspace_min_m[2], table_z_m + min_height_m)``.
    """

    mode: str = "continuous"
    v_max_mps: float = V_MAX_MPS
    delta_r_m: float = DELTA_R_M
    workspace_min_m: Vec3 = (0.15, -0.55, 0.0)
    workspace_max_m: Vec3 = (0.80, 0.55, 0.75)
    table_z_m: float = 0.0
    min_height_m: float = 0.05  # TCP over the table top
    v_far_mps: float = V_FAR_MPS  # the schedule's top speed (v_max_mps: the paper's law)
    far_gain_per_s: float = FAR_GAIN_PER_S  # full speed = clip(gain · d, v_max, v_far)
    max_speed_mps: float = 0.25  # a backstop: the law itself never exceeds v_far
    max_accel_mps2: float = 0.5  # on the commanded linear twist, braking included
    control_period_s: float = 0.05  # dt assumed for a first step with no previous one
    # the commit hands over to move_to this close: σ_e's linear brake approaches the target
    # exponentially (time constant ΔR / v_max = 0.5 s), so its last 2 cm took ~0.55 s of
    # every offer; the move_to covers them in ~0.2 s along with the orientation it aligns
    align_within_m: float = 0.03
    stall_s: float = 2.0  # a commit that gains < stall_progress_m in this long has failed
    stall_progress_m: float = 0.002

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"SharedControlConfig.mode must be one of {MODES}, got {self.mode!r}")
        for name in (
            "v_max_mps",
            "delta_r_m",
            "v_far_mps",
            "far_gain_per_s",
            "max_speed_mps",
            "max_accel_mps2",
            "control_period_s",
            "align_within_m",
            "stall_s",
            "stall_progress_m",
        ):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        if self.v_far_mps < self.v_max_mps:
            raise ValueError(
                f"SharedControlConfig.v_far_mps ({self.v_far_mps!r}) must be >= v_max_mps "
                f"({self.v_max_mps!r}): the schedule only speeds up far from the target"
            )
        lo = _check_vec3("SharedControlConfig.workspace_min_m", self.workspace_min_m)
        hi = _check_vec3("SharedControlConfig.workspace_max_m", self.workspace_max_m)
        for field_name in ("table_z_m", "min_height_m"):
            value = getattr(self, field_name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"SharedControlConfig.{field_name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"SharedControlConfig.{field_name} must be finite, got {value!r}")
            object.__setattr__(self, field_name, float(value))
        floor = max(lo[2], self.table_z_m + self.min_height_m)
        if any(lo[i] >= hi[i] for i in range(2)) or floor >= hi[2]:
            raise ValueError(
                "SharedControlConfig.workspace_min_m/workspace_max_m: the box "
                f"{lo} .. {hi} with the floor at z = {floor:.3f} m is empty"
            )
        object.__setattr__(self, "workspace_min_m", lo)
        object.__setattr__(self, "workspace_max_m", hi)
        # derived bounds, cached so a control step does not rebuild them
        object.__setattr__(self, "_lower", (lo[0], lo[1], floor))
        object.__setattr__(self, "_upper", hi)

    @property
    def lower_m(self) -> Vec3:
        """The box's lower corner with the minimum-height floor applied."""
        return self._lower  # type: ignore[attr-defined]

    @property
    def upper_m(self) -> Vec3:
        return self._upper  # type: ignore[attr-defined]

    def in_workspace(self, pos_m: Sequence[float], tol_m: float = 1e-9) -> bool:
        lo, hi = self.lower_m, self.upper_m
        return all(lo[i] - tol_m <= pos_m[i] <= hi[i] + tol_m for i in range(3))


def resolve_shared_control(
    value: SharedControlConfig | str | bool | None,
) -> SharedControlConfig:
    """A config from what ``build_root(shared_control=...)`` accepts: a config as given, a
    mode name, ``True`` (the paper's continuous mode) or ``False``/``None`` (``off``)."""
    if isinstance(value, SharedControlConfig):
        return value
    if value is None or value is False:
        return SharedControlConfig(mode="off")
    if value is True:
        return SharedControlConfig()
    if isinstance(value, str):
        return SharedControlConfig(mode=value)
    raise TypeError(
        "shared_control must be a SharedControlConfig, a mode name "
        f"{MODES}, a bool or None, got {type(value).__name__}"
    )


def pregrasp_pose(obj: SceneObject) -> Pose:
    """``P_g`` of an object: its first pre-grasp pose (the top grasp), else the default top
    pose from its geometry. Objects that cannot be grasped (bowl, plate) have no scene
    pre-grasp, so they get the default top pose too: the arm drifts to hover above them."""
    return obj.pregrasp[0] if obj.pregrasp else default_pregrasps(obj)[0]


def sigma_e(distance_m: float, delta_r_m: float = DELTA_R_M) -> float:
    """``σ_e = clip(|P_e − P| / ΔR, 0, 1)``: full speed outside ``ΔR``, linear braking inside."""
    return min(max(distance_m / delta_r_m, 0.0), 1.0)


def scheduled_speed_mps(distance_m: float, v_max_mps: float = V_MAX_MPS,
                        v_far_mps: float | None = None,
                        far_gain_per_s: float = FAR_GAIN_PER_S) -> float:
    """The full speed ``distance_m`` from the target, before ``σ_e`` (and before the mean
    confidence): ``clip(far_gain_per_s · d, v_max, v_far)``; ``v_max`` when ``v_far_mps``
    is ``None`` or not above it (the paper's constant ``v_max``)."""
    if v_far_mps is None or v_far_mps <= v_max_mps:
        return v_max_mps
    return min(max(far_gain_per_s * distance_m, v_max_mps), v_far_mps)


def current_intents(confidence: Mapping[str, float]) -> dict[str, float]:
    """``I*``: the entries with confidence ``> 0``. ``ValueError`` names an object whose
    confidence is not a number in [0, 1]."""
    out: dict[str, float] = {}
    for obj_id, c in confidence.items():
        c = float(c)
        if not (0.0 <= c <= 1.0):  # also catches NaN
            raise ValueError(f"confidence of {obj_id!r} must be in [0, 1], got {c!r}")
        if c > 0.0:
            out[obj_id] = c
    return out


def _position(pregrasp_pos_m: Mapping[str, Sequence[float]], obj_id: str) -> Sequence[float]:
    try:
        return pregrasp_pos_m[obj_id]
    except KeyError:
        raise ValueError(
            f"intent {obj_id!r} has no pre-grasp position (known: {sorted(pregrasp_pos_m)})"
        ) from None


def _virtual_target(
    live: Mapping[str, float], pregrasp_pos_m: Mapping[str, Sequence[float]]
) -> Vec3 | None:
    total = sx = sy = sz = 0.0
    for obj_id, c in live.items():
        p = _position(pregrasp_pos_m, obj_id)
        sx += c * p[0]
        sy += c * p[1]
        sz += c * p[2]
        total += c
    if total <= 0.0:
        return None
    return (sx / total, sy / total, sz / total)


def virtual_target(
    intents: Mapping[str, float], pregrasp_pos_m: Mapping[str, Sequence[float]]
) -> Vec3 | None:
    """``P = Σ c_i P_g^i / Σ c_i`` over ``I*``; ``None`` with no current intent."""
    return _virtual_target(current_intents(intents), pregrasp_pos_m)


def _toward(ee_pos_m: Sequence[float], target_m: Sequence[float], scale: float,
            v_max_mps: float, delta_r_m: float, v_far_mps: float | None = None,
            far_gain_per_s: float = FAR_GAIN_PER_S) -> Vec3:
    """``scale · v(d) · σ_e · u`` from ``ee_pos_m`` toward ``target_m``, ``v(d)`` the
    :func:`scheduled_speed_mps` (``v_max`` without a ``v_far_mps``)."""
    dx = target_m[0] - ee_pos_m[0]
    dy = target_m[1] - ee_pos_m[1]
    dz = target_m[2] - ee_pos_m[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist < 1e-12:
        return ZERO
    full = scheduled_speed_mps(dist, v_max_mps, v_far_mps, far_gain_per_s)
    k = scale * full * sigma_e(dist, delta_r_m) / dist
    return (k * dx, k * dy, k * dz)


def pre_command_velocity(
    ee_pos_m: Sequence[float],
    intents: Mapping[str, float],
    pregrasp_pos_m: Mapping[str, Sequence[float]],
    *,
    v_max_mps: float = V_MAX_MPS,
    delta_r_m: float = DELTA_R_M,
    v_far_mps: float | None = None,
    far_gain_per_s: float = FAR_GAIN_PER_S,
) -> Vec3:
    """``v_pre = (Σ c_i v_max / |I*|) σ_e u`` toward the virtual target (``ω_pre = 0``);
    zero with no current intent. With ``v_far_mps``, ``v_max`` is the speed schedule
    :func:`scheduled_speed_mps` of the distance left (the controller's default); without,
    the paper's constant. Unfiltered: see :class:`SharedController` for the safe one."""
    live = current_intents(intents)
    if not live:
        return ZERO
    target = _virtual_target(live, pregrasp_pos_m)
    assert target is not None  # live confidences are > 0
    mean_c = sum(live.values()) / len(live)
    return _toward(ee_pos_m, target, mean_c, v_max_mps, delta_r_m, v_far_mps, far_gain_per_s)


def post_command_velocity(
    ee_pos_m: Sequence[float],
    target_pos_m: Sequence[float],
    *,
    v_max_mps: float = V_MAX_MPS,
    delta_r_m: float = DELTA_R_M,
    v_far_mps: float | None = None,
    far_gain_per_s: float = FAR_GAIN_PER_S,
) -> Vec3:
    """``v_post = v_max σ_e u`` toward the committed object's pre-grasp position (``v_max``
    scheduled by the distance left with ``v_far_mps``, as in :func:`pre_command_velocity`)."""
    return _toward(ee_pos_m, target_pos_m, 1.0, v_max_mps, delta_r_m, v_far_mps,
                   far_gain_per_s)


def commit_target(intents: Mapping[str, float]) -> str | None:
    """``argmax c`` over ``I*`` (ties: the smallest id, so the choice is deterministic)."""
    live = current_intents(intents)
    if not live:
        return None
    return min(live, key=lambda k: (-live[k], k))


def braking_speed_mps(room_m: float, accel_mps2: float, dt_s: float) -> float:
    """The fastest speed toward a wall ``room_m`` away from which steps of ``dt_s`` that
    each lose at most ``accel_mps2 · dt_s`` of speed stop exactly at the wall.

    The discrete-time ``√(2 a d)``: braking from ``a dt (n + r)`` through ``a dt (n - 1 + r)``
    … ``a dt r`` covers ``a dt² (n + 1)(n / 2 + r)``; solve that for ``n`` (whole) and ``r``.
    After one step at this speed the next step's limit is exactly ``a dt`` lower, so an arm
    that follows it brakes within the acceleration limit and never overshoots.
    """
    if room_m <= 0.0:
        return 0.0
    quantum_m = accel_mps2 * dt_s * dt_s
    d = room_m / quantum_m
    n = math.floor((math.sqrt(8.0 * d + 1.0) - 1.0) / 2.0)
    r = min(max(d / (n + 1) - n / 2.0, 0.0), 1.0)
    return accel_mps2 * dt_s * (n + r)


def _clip3(p: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> list[float]:
    return [min(max(p[0], lo[0]), hi[0]), min(max(p[1], lo[1]), hi[1]),
            min(max(p[2], lo[2]), hi[2])]


def _dist2(a: Sequence[float], b: Sequence[float]) -> float:
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return dx * dx + dy * dy + dz * dz


def _project_box_ball(
    x: Sequence[float],
    centre: Sequence[float],
    lo: Sequence[float],
    hi: Sequence[float],
    radius: float,
) -> list[float]:
    """The point of ``box ∩ ball(centre, radius)`` nearest to ``x``; the box's point
    nearest to ``centre`` when the two do not meet (the box wins).

    The nearest point is ``clip(centre + s (x − centre))`` for the largest ``s`` in [0, 1]
    that keeps it in the ball (KKT of the two convex constraints); the distance grows with
    ``s`` piecewise quadratically between the axes' clipping breakpoints, so ``s`` is exact.
    """
    r2 = radius * radius
    v = _clip3(x, lo, hi)
    if _dist2(v, centre) <= r2:
        return v
    nearest = _clip3(centre, lo, hi)
    if _dist2(nearest, centre) >= r2:
        return nearest
    d = [x[i] - centre[i] for i in range(3)]
    breaks = [1.0]
    for i in range(3):
        if d[i] != 0.0:
            for bound in (lo[i], hi[i]):
                s_i = (bound - centre[i]) / d[i]
                if 0.0 < s_i < 1.0:
                    breaks.append(s_i)
    breaks.sort()
    s_lo = 0.0
    for s_hi in breaks:
        point = [centre[i] + s_hi * d[i] for i in range(3)]
        if _dist2(_clip3(point, lo, hi), centre) > r2:
            mid = 0.5 * (s_lo + s_hi)
            quad = const = 0.0
            for i in range(3):
                y = centre[i] + mid * d[i]
                if lo[i] < y < hi[i]:
                    quad += d[i] * d[i]
                else:
                    gap = min(max(y, lo[i]), hi[i]) - centre[i]
                    const += gap * gap
            s = math.sqrt(max(r2 - const, 0.0) / quad) if quad > 0.0 else s_lo
            s = min(max(s, s_lo), s_hi)
            return _clip3([centre[i] + s * d[i] for i in range(3)], lo, hi)
        s_lo = s_hi
    return v  # not reached: s = 1 is outside the ball


def safety_filter(
    ee_pos_m: Sequence[float],
    lin_mps: Sequence[float],
    prev_lin_mps: Sequence[float],
    dt_s: float,
    config: SharedControlConfig,
) -> Vec3:
    """The twist that is safe to command for the next ``dt_s``: the one nearest to
    ``lin_mps`` (capped at ``max_speed_mps``) that

    * per axis, moves toward a wall of the workspace box no faster than
      :func:`braking_speed_mps` with a third of the acceleration budget per axis
      (``a / √3``, so braking on all three axes at once still fits the limit): the arm
      never crosses a wall and stops at it smoothly; a TCP outside may only move back in;
    * differs from ``prev_lin_mps`` (the last commanded twist) by at most
      ``max_accel_mps2 · dt_s``.

    When both cannot hold (``prev_lin_mps`` came from elsewhere and heads out too fast),
    the box wins. ``ValueError`` for a bad ``dt_s`` or a non-finite twist.
    """
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    cap = config.max_speed_mps
    acc = config.max_accel_mps2
    acc_axis = acc * _AXIS_SHARE
    lo, hi = config.lower_m, config.upper_m
    x = [float(lin_mps[0]), float(lin_mps[1]), float(lin_mps[2])]
    speed = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if not math.isfinite(speed):
        raise ValueError(f"lin_mps must be finite, got {lin_mps!r}")
    if speed > cap:
        x = [c * cap / speed for c in x]
    v_lo = [-braking_speed_mps(ee_pos_m[i] - lo[i], acc_axis, dt_s) for i in range(3)]
    v_hi = [braking_speed_mps(hi[i] - ee_pos_m[i], acc_axis, dt_s) for i in range(3)]
    prev = (float(prev_lin_mps[0]), float(prev_lin_mps[1]), float(prev_lin_mps[2]))
    v = _project_box_ball(x, prev, v_lo, v_hi, acc * dt_s)
    speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if speed > cap:  # prev_lin_mps may have been faster than the cap
        v = [c * cap / speed for c in v]
    return (v[0], v[1], v[2])


class SharedController:
    """The law plus the safety filter, with the last commanded twist as its only state.

    One instance per behaviour; :meth:`reset` when the arm is known to be at rest (a new
    behaviour starts after a stop). ``ω`` is always zero: orientation is aligned by a pose
    goal after the commit.
    """

    def __init__(self, config: SharedControlConfig | None = None) -> None:
        self.config = config if config is not None else SharedControlConfig()
        self.lin_mps: Vec3 = ZERO

    def reset(self, lin_mps: Sequence[float] = ZERO) -> None:
        self.lin_mps = _check_vec3("lin_mps", lin_mps)

    def pre_command(
        self,
        ee_pos_m: Sequence[float],
        intents: Mapping[str, float],
        pregrasp_pos_m: Mapping[str, Sequence[float]],
        dt_s: float,
    ) -> Vec3:
        """The filtered ``v_pre`` for this step; exactly zero with no current intent."""
        live = current_intents(intents)
        if not live:
            self.lin_mps = ZERO
            return ZERO
        cfg = self.config
        target = _virtual_target(live, pregrasp_pos_m)
        assert target is not None
        mean_c = sum(live.values()) / len(live)
        v = _toward(ee_pos_m, target, mean_c, cfg.v_max_mps, cfg.delta_r_m, cfg.v_far_mps,
                    cfg.far_gain_per_s)
        self.lin_mps = safety_filter(ee_pos_m, v, self.lin_mps, dt_s, cfg)
        return self.lin_mps

    def post_command(
        self, ee_pos_m: Sequence[float], target_pos_m: Sequence[float], dt_s: float
    ) -> Vec3:
        """The filtered ``v_post`` toward the committed pre-grasp position."""
        cfg = self.config
        v = _toward(ee_pos_m, target_pos_m, 1.0, cfg.v_max_mps, cfg.delta_r_m, cfg.v_far_mps,
                    cfg.far_gain_per_s)
        self.lin_mps = safety_filter(ee_pos_m, v, self.lin_mps, dt_s, cfg)
        return self.lin_mps


def time_control_step_us(
    n_objects: int = 10,
    steps: int = 2000,
    *,
    rng: np.random.Generator | None = None,
    config: SharedControlConfig | None = None,
    timer: Callable[[], float] = time.perf_counter,
) -> float:
    """Mean wall time of one :meth:`SharedController.pre_command` step, in µs, for
    ``n_objects`` intents on the table (the benchmark's "control step" figure). The end
    effector moves with the commanded twist, as it would on the robot."""
    if n_objects < 1 or steps < 1:
        raise ValueError(f"n_objects and steps must be >= 1, got {n_objects!r}, {steps!r}")
    rng = rng if rng is not None else np.random.default_rng(0)
    ids = [f"obj{k}" for k in range(n_objects)]
    xy = rng.uniform((0.30, -0.30), (0.65, 0.30), size=(n_objects, 2))
    z = rng.uniform(0.12, 0.35, size=n_objects)
    pregrasps = {
        k: (float(p[0]), float(p[1]), float(h)) for k, p, h in zip(ids, xy, z, strict=True)
    }
    confidence = {k: float(c) for k, c in zip(ids, rng.uniform(0.0, 1.0, n_objects), strict=True)}
    controller = SharedController(config)
    dt_s = controller.config.control_period_s
    ee = [0.35, 0.0, 0.40]
    start = timer()
    for _ in range(steps):
        v = controller.pre_command(ee, confidence, pregrasps, dt_s)
        ee[0] += v[0] * dt_s
        ee[1] += v[1] * dt_s
        ee[2] += v[2] * dt_s
    return (timer() - start) / steps * 1e6
