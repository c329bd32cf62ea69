"""What a live session runs on: one frozen, validated parameter object.

Why a dataclass: the CLI, the bench and the tests build sessions with different worlds,
rates and sizes; every field is checked once, here, with a message naming it, before a
world is built or a port is opened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from glance_say_bt.intent.choice import INTENT_CHOICES
from glance_say_bt.live.specs import GazeSpec, parse_camera, parse_robot

if TYPE_CHECKING:
    from glance_say_bt.registry import PrimitiveRegistry

WORLDS = ("sim", "kinematic")
PERCEPTION = ("projected", "rendered")
ROBOT_CAMERAS = ("scene", "wrist")
MATCHERS = ("embedding", "keyword")

DEFAULT_HOST = "127.0.0.1"  # this machine only
DEFAULT_PORT = 8765
DEFAULT_SIM_SCENE = "demo"  # the demo's table: a cup under a box, a bowl, a plate
DEFAULT_KINEMATIC_SCENE = "cup_under_box"  # a MockScene constructor


@dataclass(frozen=True)
class LiveConfig:
    """A live session's settings.

    ``world``: ``"sim"`` (the MuJoCo twin, default) or ``"kinematic"`` (the ideal arm; no
    camera images, the page draws the ellipses on a plain view). ``scene``: a packaged scene
    name or a scene file for ``sim``, a :class:`~glance_say_bt.sim.mock_scenes.MockScene`
    name for ``kinematic`` (``None``: :data:`DEFAULT_SIM_SCENE` /
    :data:`DEFAULT_KINEMATIC_SCENE`). ``rate_hz`` is the tree's tick rate (the twin steps
    ``1 / rate_hz`` of physics per tick, in real time). ``ego_fps`` / ``robot_fps`` are the
    streams' frame rates; ``ego_size_px`` is the user's fisheye image (the page's gaze
    pixels), ``robot_size_px`` the robot view's. ``robot_camera``: ``"scene"`` (a fixed view
    of the arm and the table) or ``"wrist"`` (the hand's RGB-D camera). ``perception``:
    ``"projected"`` ellipses from the twin's state (default) or ``"rendered"`` (the ego
    frames through the detector and ByteTrack). ``log_path``: the JSONL run log (``None``:
    none). ``speak``: the robot's lines are also spoken by espeak-ng on the server (the page
    speaks them through the browser either way). ``gaze``: ``"mouse"`` (the page's pointer,
    default), ``"aria-replay:DIR"`` (a recorded Aria session, played at ``gaze_speed`` times
    real time on the session's clock, looping) or ``"aria-stream[:PORT]"`` (Aria glasses
    streaming); see :mod:`glance_say_bt.live.devices`. ``robot``: ``"world"`` (the world's
    own arm), ``"franky:HOST"`` (a Franka through franky) or ``"franky-dry-run"`` (franky's
    motions logged, an ideal arm moved); ``camera``: ``"world"`` or ``"realsense[:SERIAL]"``
    (the robot view from a RealSense; its loss stops the arm). Devices need
    ``world="kinematic"``: the tree then plans on ``scene``, the table as it was set up, or
    (a RealSense on a Franka) on what the arm's look-around saw. ``hand_eye``: that camera's
    hand-eye calibration file (:func:`~glance_say_bt.devices.look_around.load_hand_eye`;
    ``None``: the twin's bracket, a placeholder).
    ``intent``: the tree's intent estimator (``"sticky-glance"``, the paper's rule, or
    ``"sticky-glance+"``). ``registry``: the primitives the tree understands (``None``: the
    built-ins; ``live --plugin`` adds a designer's).
    """

    world: str = "sim"
    scene: str | None = None
    rate_hz: float = 20.0
    ego_fps: float = 10.0
    robot_fps: float = 5.0
    ego_size_px: tuple[int, int] = (640, 480)
    robot_size_px: tuple[int, int] = (480, 360)
    robot_camera: str = "scene"
    perception: str = "projected"
    matcher: str = "embedding"
    log_path: Path | None = None
    seed: int = 0
    speak: bool = False
    gaze: str = "mouse"
    gaze_speed: float = 1.0
    robot: str = "world"
    camera: str = "world"
    hand_eye: Path | None = None
    intent: str = "sticky-glance"
    registry: PrimitiveRegistry | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        _choice("world", self.world, WORLDS)
        _choice("perception", self.perception, PERCEPTION)
        _choice("robot_camera", self.robot_camera, ROBOT_CAMERAS)
        _choice("matcher", self.matcher, MATCHERS)
        for name in ("rate_hz", "ego_fps", "robot_fps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or not 0 < value <= 200:
                raise ValueError(f"LiveConfig.{name} must be a rate in (0, 200] Hz, got "
                                 f"{value!r}")
        for name in ("ego_size_px", "robot_size_px"):
            size = getattr(self, name)
            pair = isinstance(size, (tuple, list)) and len(size) == 2
            if not pair or not all(isinstance(v, int) and not isinstance(v, bool)
                                   and 16 <= v <= 4096 for v in size):
                raise ValueError(f"LiveConfig.{name} must be (width, height) in pixels, "
                                 f"16..4096 each, got {size!r}")
        if self.perception == "rendered" and self.world != "sim":
            raise ValueError("LiveConfig: perception='rendered' needs world='sim' (the "
                             "kinematic world has no cameras)")
        GazeSpec.parse(self.gaze)  # ValueError naming the value
        _choice("intent", self.intent, tuple(INTENT_CHOICES))
        for name, parse in (("robot", parse_robot), ("camera", parse_camera)):
            if parse(getattr(self, name))[0] != "world" and self.world != "kinematic":
                raise ValueError(f"LiveConfig: --{name} {getattr(self, name)} drives a real "
                                 "device, which needs --world kinematic (the twin has its "
                                 "own simulated arm and cameras)")
        if self.hand_eye is not None:
            from glance_say_bt.devices.look_around import load_hand_eye

            load_hand_eye(self.hand_eye)  # ValueError naming the file and the fault
            if parse_camera(self.camera)[0] == "world":
                raise ValueError("LiveConfig: --hand-eye calibrates a device camera; give "
                                 "--camera realsense[:SERIAL] too")
        speed = self.gaze_speed
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) \
                or not math.isfinite(speed) or not 0 < speed <= 100:
            raise ValueError(f"LiveConfig.gaze_speed must be in (0, 100] (1: real time), got "
                             f"{speed!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"LiveConfig.seed must be an integer >= 0, got {self.seed!r}")

    @property
    def scene_name(self) -> str:
        """The scene this session plays (the world's default when none was given)."""
        if self.scene is not None:
            return self.scene
        return DEFAULT_SIM_SCENE if self.world == "sim" else DEFAULT_KINEMATIC_SCENE


def _choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"LiveConfig.{name} must be one of {', '.join(choices)}; got "
                         f"{value!r}")
