"""The device choices of a live session, parsed: ``--gaze``, ``--robot``, ``--camera``,
and the builders of the real robot and camera behind them.

Why apart from :mod:`glance_say_bt.live.devices`: the config and the world check and build
these without importing the streams and frames the session's device plumbing needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from glance_say_bt.clock import Clock

GAZE_KINDS = ("mouse", "aria-replay:DIR", "aria-stream[:PORT]")


@dataclass(frozen=True)
class GazeSpec:
    """A parsed ``--gaze`` value: ``kind`` is ``mouse``, ``aria-replay`` or ``aria-stream``;
    ``folder`` the recording (replay), ``port`` the stream receiver's (stream)."""

    kind: str
    folder: Path | None = None
    port: int | None = None

    @classmethod
    def parse(cls, text: str) -> GazeSpec:
        """``ValueError`` naming the value and the forms there are."""
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"--gaze must be one of {', '.join(GAZE_KINDS)}; got {text!r}")
        kind, _, arg = text.strip().partition(":")
        if kind == "mouse" and not arg:
            return cls("mouse")
        if kind == "aria-replay" and arg:
            return cls("aria-replay", folder=Path(arg))
        if kind == "aria-stream":
            if not arg:
                return cls("aria-stream")
            if arg.isdigit() and 0 < int(arg) <= 65535:
                return cls("aria-stream", port=int(arg))
            raise ValueError(f"--gaze aria-stream:PORT takes a port 1..65535; got {arg!r}")
        raise ValueError(f"--gaze must be one of {', '.join(GAZE_KINDS)}; got {text!r}")

    def __str__(self) -> str:
        if self.kind == "aria-replay":
            return f"aria-replay:{self.folder}"
        return self.kind if self.port is None else f"{self.kind}:{self.port}"


ROBOT_KINDS = ("world", "franky:HOST", "franky-dry-run")
CAMERA_KINDS = ("world", "realsense", "realsense:SERIAL")
#: ``--robot sim|kinematic`` name the world's own arm and so the world; ``--camera sim``
#: the world's own cameras (the issue's spelling; ``world`` says the same for either world)
ROBOT_WORLDS = ("sim", "kinematic")


def resolve_world(world: str | None, robot: str | None, camera: str | None
                  ) -> tuple[str, str, str]:
    """``(world, robot, camera)`` from the command line's ``--world --robot --camera``,
    any of them left out (``None``). ``--robot sim|kinematic`` picks the world; a real
    device (franky, a RealSense) picks the kinematic world, where nothing simulates an arm
    or a camera that the device would contradict. Raises ``ValueError`` naming the clash
    (``--world sim --robot kinematic``, or the twin with a real device)."""
    robot_text = "world" if robot is None else str(robot).strip()
    camera_text = "world" if camera is None else str(camera).strip()
    from_robot = robot_text if robot_text in ROBOT_WORLDS else None
    if from_robot is not None:
        robot_text = "world"
    if camera_text == "sim":
        camera_text = "world"
    real = []
    for name, text, parse, also in (("robot", robot_text, parse_robot, ROBOT_WORLDS),
                                    ("camera", camera_text, parse_camera, ("sim",))):
        try:
            kind = parse(text)[0]
        except ValueError:
            kinds = ROBOT_KINDS if name == "robot" else CAMERA_KINDS
            raise ValueError(f"--{name} must be one of {', '.join((*also, *kinds))}; got "
                             f"{text!r}") from None
        if kind != "world":
            real.append(f"--{name} {text}")
    if world is not None and from_robot is not None and world != from_robot:
        raise ValueError(f"--world {world} and --robot {from_robot} name two worlds; give one")
    if from_robot is not None and from_robot != "kinematic" and real:
        raise ValueError(f"--robot {from_robot} is the twin's arm; {real[0]} is a real device, "
                         "which needs the kinematic world (the twin simulates its own arm "
                         "and cameras)")
    chosen = world or from_robot or ("kinematic" if real else "sim")
    return chosen, robot_text, camera_text


def parse_robot(text: str) -> tuple[str, str | None]:
    """``--robot``: ``("world", None)`` (the world's own arm), ``("franky", host)`` or
    ``("franky-dry-run", None)``; ``ValueError`` naming the value otherwise."""
    kind, _, arg = str(text).strip().partition(":")
    if kind in ("world", "franky-dry-run") and not arg:
        return kind, None
    if kind == "franky" and arg.strip():
        return kind, arg.strip()
    raise ValueError(f"--robot must be one of {', '.join(ROBOT_KINDS)}; got {text!r}")


def parse_camera(text: str) -> tuple[str, str | None]:
    """``--camera``: ``("world", None)`` or ``("realsense", serial or None)``."""
    kind, sep, arg = str(text).strip().partition(":")
    if kind == "world" and not sep:
        return kind, None
    if kind == "realsense" and (not sep or arg.strip()):
        return kind, arg.strip() or None
    raise ValueError(f"--camera must be one of {', '.join(CAMERA_KINDS)}; got {text!r}")


def build_robot(spec: tuple[str, str | None], scene: Any) -> Any:
    """A :class:`~glance_say_bt.devices.franky_robot.FrankyRobot` for ``spec`` (the scene is
    the tree's belief of the table, which the arm's holding updates)."""
    from glance_say_bt.devices.franky_robot import FrankyRobot

    kind, host = spec
    return FrankyRobot(host, scene=scene, dry_run=kind == "franky-dry-run")


def build_camera(spec: tuple[str, str | None], clock: Clock) -> Any:
    """A :class:`~glance_say_bt.devices.realsense.RealSenseCamera` for ``spec``."""
    from glance_say_bt.devices.realsense import RealSenseCamera

    return RealSenseCamera(spec[1], clock=clock)
