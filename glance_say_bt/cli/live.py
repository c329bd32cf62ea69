"""``glance-say live``: serve the page where a person drives the twin with the mouse as the
gaze and typed or spoken commands (:mod:`glance_say_bt.live`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

from glance_say_bt.cli.common import DEFAULT_OUT, check_float, check_int, check_output_file
from glance_say_bt.cli.demo import add_intent_option
from glance_say_bt.cli.plugins import add_plugin_option, plugin_registry


def add_parsers(sub: Any) -> None:
    """Add ``live`` to the top-level subparsers ``sub``."""
    from glance_say_bt.live.config import (
        DEFAULT_HOST,
        DEFAULT_PORT,
        PERCEPTION,
        ROBOT_CAMERAS,
        WORLDS,
    )

    live = sub.add_parser(
        "live",
        help="drive the twin yourself in a browser: the mouse is your gaze, type or say "
        "the command",
        description="Serves one page on localhost: the user's ego view rendered from the "
        "twin's head camera (move the mouse over it: that is where you look; leave the "
        "image or hold Space to blink), the robot's view, a command box and a microphone "
        "button, the tree as it ticks, the scene graph, the dialogue and a Stop button. The "
        "arm drifts toward what you look at, commits when you give a command, asks "
        "'Shall I ...?' and does it when you say yes. Every session writes a run log "
        "(glance-say replay / report read it). The JSON window for tools: GET /state, POST "
        "/gaze, /say, /audio (a WAV), /stop. Ctrl-C stops the arm and ends the session.",
    )
    live.add_argument("--world", choices=WORLDS, default=None,
                      help="sim: the MuJoCo twin (default); kinematic: the ideal arm, no "
                      "camera images (the default with a real --robot or --camera)")
    live.add_argument("--scene", default=None, metavar="NAME|FILE",
                      help="sim: a packaged scene name or a scene file (default: demo); "
                      "kinematic: standard, cup_under_box (default), cup_in_bowl, "
                      "overlapping, ten_objects")
    live.add_argument("--host", default=DEFAULT_HOST,
                      help=f"address to listen on (default {DEFAULT_HOST}: this machine "
                      "only; 0.0.0.0 lets anyone on the network see the page and drive the "
                      "arm, with no login)")
    live.add_argument("--port", type=int, default=DEFAULT_PORT,
                      help=f"port (default {DEFAULT_PORT})")
    live.add_argument("--open", action="store_true", help="open the page in a browser")
    live.add_argument("--perception", choices=PERCEPTION, default="projected",
                      help="projected: ego ellipses from the twin's state (default); "
                      "rendered: ego frames through the detector and ByteTrack (sim only)")
    live.add_argument("--robot-camera", choices=ROBOT_CAMERAS, default="scene",
                      help="the robot view: a fixed view of the arm (scene, default) or the "
                      "wrist camera")
    live.add_argument("--matcher", choices=("embedding", "keyword"), default="embedding",
                      help="the command matcher (default: the paper's sentence embeddings)")
    live.add_argument("--speak", action="store_true",
                      help="also speak the robot's lines on this machine with espeak-ng "
                      "(the page speaks them through the browser either way)")
    live.add_argument("--gaze", default="mouse", metavar="mouse|aria-replay:DIR|aria-stream",
                      help="where the gaze comes from: the page's mouse (default), a recorded "
                      "Aria session (a folder with gaze.jsonl from 'glance-say gaze import' "
                      "or an MPS eye-gaze CSV; it loops), or Aria glasses streaming "
                      "(aria-stream[:PORT], the aria-stream extra). A device's pixels are "
                      "scaled into the ego image (docs/live.md)")
    live.add_argument("--gaze-speed", type=float, default=1.0, metavar="X",
                      help="play a recorded gaze X times real time (default 1)")
    live.add_argument("--robot", default=None,
                      metavar="sim|kinematic|franky:HOST|franky-dry-run",
                      help="the arm: the world's own (default; sim or kinematic also picks "
                      "that world, world says the world's own either way), a Franka Panda "
                      "through franky (the franka extra; the kinematic world), or franky's "
                      "motions only logged (franky-dry-run). Real hardware: read "
                      "docs/hardware.md first")
    live.add_argument("--camera", default=None, metavar="sim|realsense[:SERIAL]",
                      help="the robot view: the world's (default; also written sim or world) "
                      "or a RealSense (the realsense extra; the kinematic world); losing it "
                      "stops the arm")
    live.add_argument("--hand-eye", type=Path, default=None, metavar="FILE",
                      help="the --camera's hand-eye calibration: JSON, a 4x4 tcp_T_camera "
                      "in metres (docs/hardware.md); default the twin's bracket, a "
                      "placeholder")
    add_intent_option(live)
    live.add_argument("--log", type=Path, default=DEFAULT_OUT / "live.jsonl", metavar="FILE",
                      help="the run log (default results/live.jsonl)")
    add_plugin_option(live)
    live.set_defaults(handler=cmd_live)


def cmd_live(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.intent.choice import DEFAULT_INTENT
    from glance_say_bt.live.config import LiveConfig
    from glance_say_bt.live.run import run_live
    from glance_say_bt.live.specs import resolve_world

    log_path: Path = check_output_file(args.log, "--log")
    check_int(args.port, "--port", minimum=0, maximum=65535)
    check_float(args.gaze_speed, "--gaze-speed", minimum=0.0, inclusive=False)
    # ValueError naming a clash of --world/--robot/--camera: said, exit 2
    world, robot, camera = resolve_world(args.world, args.robot, args.camera)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    config = LiveConfig(world=world, scene=args.scene, perception=args.perception,
                        robot_camera=args.robot_camera, matcher=args.matcher,
                        log_path=log_path, speak=args.speak, gaze=args.gaze,
                        gaze_speed=args.gaze_speed, robot=robot, camera=camera,
                        hand_eye=args.hand_eye,
                        intent=getattr(args, "intent", None) or DEFAULT_INTENT,
                        registry=plugin_registry(getattr(args, "plugin", ())))
    try:
        return run_live(config, host=args.host, port=args.port, open_browser=args.open,
                        say=lambda text: console.print(escape(text)))
    except KeyboardInterrupt:
        return 0
    except (ImportError, ConnectionError, RuntimeError) as exc:
        # a device's package (an install extra) is missing, the robot is unreachable, or
        # no camera answers (CameraUnavailable): said, exit 2, nothing started
        console.print(f"[bold red]error:[/] {escape(str(exc))}")
        return 2
