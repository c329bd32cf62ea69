"""Physics faults on the MuJoCo twin, as a :class:`~glance_say_bt.trees.root.Session` hook.

- ``slip`` (per carry): when the hand closes on an object, it is decided whether this carry
  slips. If so, once the object is lifted at least :data:`SLIP_MIN_LIFT_M` above where it
  was grasped and the TCP moves faster than :data:`SLIP_MIN_SPEED_MPS` (a few such ticks
  later, drawn), the object's contacts become frictionless — its geoms get the highest
  contact priority and zero friction, so MuJoCo uses their friction, not the finger
  pads' — and a downward force of its own weight helps it out against wedging. It falls
  for real; the fingers close on nothing and ``holding()`` reports ``None``. Friction,
  priority and force are restored once it is out of the hand (after at least
  :data:`SLIP_RELEASE_S`), so it lands and rests like any dropped object.
- ``user_moves_object`` (per run): it is decided at the start whether the user moves an
  object in this run; if so, after a drawn number of ticks of an executing command (the
  tree's ``ExecuteCommand`` RUNNING), a resting, clear, unheld object on the table — one of
  the command's objects where possible — is teleported at rest to a free spot 4–20 cm away
  (:meth:`SceneGraph.free_spot`, kept clear of the hand), with whatever is in or on it. A
  hand-placed object is at rest where it is put: that is the physics-consistent teleport.
- ``unreachable_target`` (per run, before it): :func:`make_unreachable` puts the target at
  the free far corner of the table, about 0.97 m from the base, beyond the Panda's
  0.855 m reach; :func:`maybe_make_unreachable` does it with the config's probability.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from glance_say_bt.faults.config import FaultConfig
from glance_say_bt.faults.log import FaultLog
from glance_say_bt.spatial import Pose
from glance_say_bt.topology.scene_graph import SceneGraph

if TYPE_CHECKING:
    from glance_say_bt.sim.twin import SimTwin
    from glance_say_bt.trees.root import Session

SLIP_MIN_LIFT_M = 0.03  # the object is in transport once this far above its grasp height
SLIP_MIN_SPEED_MPS = 0.02  # ... and the TCP is moving at least this fast
SLIP_MAX_DELAY_TICKS = 10  # the slip comes 0..this many transport ticks later (drawn)
SLIP_RELEASE_S = 0.3  # friction stays off at least this long
SLIP_TIMEOUT_S = 2.0  # give up (restore friction) if the object is somehow still held
SLIP_PRIORITY = 100  # geom priority that makes the object's friction win in its contacts
MOVE_MIN_M, MOVE_MAX_M = 0.04, 0.20  # how far the user moves an object
MOVE_HAND_CLEARANCE_M = 0.12  # the new spot keeps this far (horizontally) from the TCP
MOVE_AFTER_TICKS = (5, 20)  # ticks of ExecuteCommand before the user moves it (drawn; 40
# until the arm got faster in issue 22: a grasp then ended before a late draw came)
RESTING_SPEED_MPS = 0.01  # an object slower than this counts as at rest
FAR_CORNER_MARGIN_M = 0.02  # the unreachable spot keeps this far from the table's edges


class WorldFaults:
    """Slips and user-moved objects on ``twin``; call it after each tick (``on_tick``)."""

    def __init__(self, twin: SimTwin, config: FaultConfig, rng: np.random.Generator,
                 log: FaultLog) -> None:
        self.twin, self.config, self.rng, self.log = twin, config, rng, log
        self._held: str | None = twin.robot.holding()
        self._slip_plan: dict[str, Any] | None = None  # this carry's slip, if any
        self._slipping: dict[str, Any] | None = None  # friction off: what to restore
        self._last_tcp: np.ndarray | None = None
        self._last_t: float | None = None
        self.move_planned = config.user_moves_object > 0 and \
            bool(rng.random() < config.user_moves_object)
        self._move_after = int(rng.integers(MOVE_AFTER_TICKS[0], MOVE_AFTER_TICKS[1] + 1)) \
            if self.move_planned else 0
        self._executing_ticks = 0
        self.moved: tuple[str, Pose, Pose] | None = None  # (object, from, to) once done
        self.slips: list[str] = []

    def __call__(self, session: Session | None = None) -> None:
        t = self.twin.clock.now_s()
        tcp = np.asarray(self.twin.robot.ee_pose().pos_m, dtype=float)
        speed = 0.0
        if self._last_tcp is not None and self._last_t is not None and t > self._last_t:
            speed = float(np.linalg.norm(tcp - self._last_tcp)) / (t - self._last_t)
        self._last_tcp, self._last_t = tcp, t
        if self._slipping is not None:
            self._end_slip(t)
        elif self.config.slip > 0:
            self._watch_carry(t, speed)
        if self.move_planned and self.moved is None and session is not None:
            self._watch_execution(t, session)

    # --- slip --------------------------------------------------------------------------------
    def _watch_carry(self, t: float, speed: float) -> None:
        held = self.twin.robot.holding()
        if held != self._held:
            self._held = held
            self._slip_plan = None
            if held is not None and self.rng.random() < self.config.slip:
                self._slip_plan = {"obj": held,
                                   "z0": float(self.twin.world.body_pose(held).pos_m[2]),
                                   "delay": int(self.rng.integers(SLIP_MAX_DELAY_TICKS + 1))}
        plan = self._slip_plan
        if plan is None or held != plan["obj"]:
            return
        lifted = float(self.twin.world.body_pose(held).pos_m[2]) - plan["z0"]
        if lifted < SLIP_MIN_LIFT_M or speed < SLIP_MIN_SPEED_MPS:
            return
        if plan["delay"] > 0:
            plan["delay"] -= 1
            return
        self._slip_plan = None
        self._start_slip(t, held, lifted, speed)

    def _object_geoms(self, obj: str) -> tuple[np.ndarray, int]:
        import mujoco

        m = self.twin.world.model
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.twin.world.object_bodies[obj])
        return np.flatnonzero(m.geom_bodyid == body), body

    def _start_slip(self, t: float, obj: str, lifted: float, speed: float) -> None:
        m, d = self.twin.world.model, self.twin.world.data
        geoms, body = self._object_geoms(obj)
        self._slipping = {"obj": obj, "t0": t, "geoms": geoms, "body": body,
                          "friction": m.geom_friction[geoms].copy(),
                          "priority": m.geom_priority[geoms].copy()}
        m.geom_friction[geoms] = 0.0
        m.geom_priority[geoms] = SLIP_PRIORITY
        weight_n = float(m.body_subtreemass[body]) * float(-m.opt.gravity[2])
        d.xfrc_applied[body, :] = 0.0
        d.xfrc_applied[body, 2] = -weight_n
        self.slips.append(obj)
        self.log.record(t, "slip", f"{obj} slips out of the fingers {lifted * 100:.0f} cm up, "
                                   f"TCP at {speed:.2f} m/s")

    def _end_slip(self, t: float) -> None:
        s = self._slipping
        assert s is not None
        elapsed = t - s["t0"]
        out = self.twin.robot.holding() != s["obj"]
        if elapsed < SLIP_RELEASE_S or (not out and elapsed < SLIP_TIMEOUT_S):
            return
        m, d = self.twin.world.model, self.twin.world.data
        m.geom_friction[s["geoms"]] = s["friction"]
        m.geom_priority[s["geoms"]] = s["priority"]
        d.xfrc_applied[s["body"], :] = 0.0
        self._slipping = None
        self._held = self.twin.robot.holding()

    @property
    def slipping(self) -> bool:
        """Friction of a slipping object is off right now."""
        return self._slipping is not None

    # --- user moves an object ----------------------------------------------------------------
    def _watch_execution(self, t: float, session: Session) -> None:
        from glance_say_bt.trees.dialogue import ExecuteCommand

        if not any(isinstance(n, ExecuteCommand) and n.status.name == "RUNNING"
                   for n in session.tree.root.iterate()):
            return
        self._executing_ticks += 1
        if self._executing_ticks < self._move_after:
            return
        from glance_say_bt.trees import keys

        command = session.blackboard(keys.COMMAND)
        named = [v for v in (getattr(command, "params", None) or {}).values()
                 if isinstance(v, str)]
        moved = move_resting_object(self.twin, self.rng, prefer=named)
        if moved is None:
            return  # nothing movable now: try again next tick
        self.moved = moved
        obj, old, new = moved
        self.log.record(t, "user_moves_object",
                        f"user moved {obj} {old.distance_m(new) * 100:.0f} cm to "
                        f"({new.pos_m[0]:.3f}, {new.pos_m[1]:.3f}) m")


def _speed_mps(twin: SimTwin, obj: str) -> float:
    import mujoco

    m, d = twin.world.model, twin.world.data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, twin.world.object_bodies[obj])
    twist = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, twist, 0)
    return float(np.linalg.norm(twist[3:]))


def movable_objects(twin: SimTwin) -> list[str]:
    """Objects resting on a support with nothing on or in them and not held (sorted)."""
    scene, held = twin.scene, twin.robot.holding()
    supports = {s.id for s in scene.supports()}
    out = []
    for o in scene.objects():
        rel = scene.relation_of(o.id)
        if o.id == held or rel is None or rel[0] != "on" or rel[1] not in supports:
            continue
        if scene.on_top_of(o.id) or scene.contents(o.id) or o.id not in twin.world.object_bodies:
            continue
        if _speed_mps(twin, o.id) > RESTING_SPEED_MPS:
            continue
        out.append(o.id)
    return sorted(out)


def move_resting_object(twin: SimTwin, rng: np.random.Generator, *,
                        prefer: list[str] | tuple[str, ...] = (),
                        tries: int = 16) -> tuple[str, Pose, Pose] | None:
    """Teleport one movable object (one of ``prefer`` where possible) at rest to a free spot
    4–20 cm from where it is, clear of the hand; ``(id, from, to)`` or ``None`` when no
    object or spot fits. The scene graph is synced."""
    candidates = movable_objects(twin)
    if not candidates:
        return None
    preferred = [c for c in candidates if c in prefer]
    pool = preferred or candidates
    obj = pool[int(rng.integers(len(pool)))]
    scene = twin.scene
    old = twin.world.body_pose(obj)
    tcp = np.asarray(twin.robot.ee_pose().pos_m[:2])
    size = scene.object(obj).size_m
    for _ in range(tries):
        r = rng.uniform(MOVE_MIN_M + 0.02, MOVE_MAX_M)
        a = rng.uniform(-math.pi, math.pi)
        near = (old.pos_m[0] + r * math.cos(a), old.pos_m[1] + r * math.sin(a))
        spot = scene.free_spot(near, size, exclude=(obj,), clearance_m=0.03,
                               yaw_rad=scene.object(obj).pose.yaw_rad)
        if spot is None:
            continue
        xy = np.asarray(spot.pos_m[:2])
        dist = float(np.linalg.norm(xy - np.asarray(old.pos_m[:2])))
        if not MOVE_MIN_M <= dist <= MOVE_MAX_M:
            continue
        if float(np.linalg.norm(xy - tcp)) < MOVE_HAND_CLEARANCE_M:
            continue
        new = Pose((float(xy[0]), float(xy[1]), old.pos_m[2]), old.quat_xyzw)
        twin.world.set_object_pose(obj, new, carry=True)
        twin.sync()
        return obj, old, new
    return None


# --- unreachable target ------------------------------------------------------------------
_T = TypeVar("_T")


def _far_corner(table_x: tuple[float, float], table_y: tuple[float, float],
                half_xy: tuple[float, float], others: list[tuple[float, float, float]],
                ) -> tuple[float, float]:
    """The far corner of the table (x high, |y| high) with room for a footprint of
    ``half_xy``; ``others``: (x, y, radius) of what stands there already."""
    x = table_x[1] - half_xy[0] - FAR_CORNER_MARGIN_M
    best = None
    for y in (table_y[1] - half_xy[1] - FAR_CORNER_MARGIN_M,
              table_y[0] + half_xy[1] + FAR_CORNER_MARGIN_M):
        r = math.hypot(*half_xy)
        clear = min((math.hypot(x - ox, y - oy) - orad - r for ox, oy, orad in others),
                    default=math.inf)
        if best is None or clear > best[0]:
            best = (clear, y)
    assert best is not None
    if best[0] < 0:
        raise ValueError("make_unreachable: both far corners of the table are taken")
    return x, best[1]


def make_unreachable(target: _T, obj_id: str, *, log: FaultLog | None = None,
                     t_s: float = 0.0) -> _T:
    """Put ``obj_id`` (standing on the table) at the table's free far corner, beyond the
    arm's reach, with whatever is on or in it. ``target``: a
    :class:`~glance_say_bt.sim.scene_file.SceneSpec` (returns a new spec; build the world
    from it), a :class:`~glance_say_bt.sim.twin.SimTwin` (teleported at rest, synced) or a
    :class:`SceneGraph` (the kinematic world; moved in place). Returns the (new) target.
    ``ValueError`` when the object is not on the table or both corners are taken."""
    from glance_say_bt.sim.scene_file import TABLE_ID, TABLE_X_M, TABLE_Y_M, SceneSpec

    if isinstance(target, SceneSpec):
        spec = target
        obj = spec.object(obj_id)
        if obj.relation != ("on", TABLE_ID):
            raise ValueError(f"make_unreachable: {obj_id!r} must stand on the table, it is "
                             f"{obj.relation[0]} {obj.relation[1]!r}")
        moving = {obj_id}
        for o in spec.objects:  # file order: a parent comes before what rests on it
            if o.relation[1] in moving:
                moving.add(o.id)
        others = [(o.pose.pos_m[0], o.pose.pos_m[1], math.hypot(*o.cls.size_m[:2]) / 2)
                  for o in spec.objects if o.id not in moving]
        half = (obj.cls.size_m[0] / 2, obj.cls.size_m[1] / 2)
        x, y = _far_corner(TABLE_X_M, TABLE_Y_M, (max(half), max(half)), others)
        dx, dy = x - obj.pose.pos_m[0], y - obj.pose.pos_m[1]
        shift = Pose((dx, dy, 0.0))
        objects = tuple(dataclasses.replace(o, pose=shift.compose(o.pose)) if o.id in moving
                        else o for o in spec.objects)
        if log is not None:
            log.record(t_s, "unreachable_target", f"{obj_id} put at ({x:.2f}, {y:.2f}) m, "
                                                  f"{math.hypot(x, y):.2f} m from the base")
        return dataclasses.replace(spec, objects=objects)  # type: ignore[return-value]

    scene: SceneGraph = target.scene if hasattr(target, "world") else target  # type: ignore
    if not isinstance(scene, SceneGraph):
        raise TypeError(f"make_unreachable: need a SceneSpec, SimTwin or SceneGraph, got "
                        f"{target!r}")
    rel = scene.relation_of(obj_id)
    supports = {s.id: s for s in scene.supports()}
    if rel is None or rel[0] != "on" or rel[1] not in supports:
        raise ValueError(f"make_unreachable: {obj_id!r} must stand on a support, it is {rel}")
    table = supports[rel[1]]
    tx, ty = table.pose.pos_m[0], table.pose.pos_m[1]
    table_x = (tx - table.size_m[0] / 2, tx + table.size_m[0] / 2)
    table_y = (ty - table.size_m[1] / 2, ty + table.size_m[1] / 2)
    carried = set(scene.above(obj_id)) | {obj_id}
    others = [(o.pose.pos_m[0], o.pose.pos_m[1], math.hypot(*o.size_m[:2]) / 2)
              for o in scene.objects() if o.id not in carried]
    obj = scene.object(obj_id)
    r = math.hypot(*obj.size_m[:2]) / 2
    x, y = _far_corner(table_x, table_y, (r, r), others)
    if hasattr(target, "world"):
        twin: Any = target
        old = twin.world.body_pose(obj_id)
        twin.world.set_object_pose(obj_id, Pose((x, y, old.pos_m[2]), old.quat_xyzw), carry=True)
        twin.sync()
    else:
        old = obj.pose
        scene.set_pose(obj_id, Pose((x, y, old.pos_m[2]), old.quat_xyzw))
    if log is not None:
        log.record(t_s, "unreachable_target", f"{obj_id} put at ({x:.2f}, {y:.2f}) m, "
                                              f"{math.hypot(x, y):.2f} m from the base")
    return target


def maybe_make_unreachable(target: _T, obj_id: str, config: FaultConfig,
                           rng: np.random.Generator, log: FaultLog, *, t_s: float = 0.0) -> _T:
    """:func:`make_unreachable` with probability ``config.unreachable_target`` (one draw
    per run, before it); otherwise ``target`` unchanged."""
    if config.unreachable_target > 0 and rng.random() < config.unreachable_target:
        return make_unreachable(target, obj_id, log=log, t_s=t_s)
    return target
