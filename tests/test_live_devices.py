"""``glance-say live --gaze aria-replay:DIR``: a real wearer's recorded Aria gaze (the MPS
sample, imported to ego pixels by ``glance-say gaze import``) drives a live session's tree;
the page's mouse is then refused with a message, and a gaze device that goes quiet stops
the arm once, saying why."""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from glance_say_bt.cli import main
from glance_say_bt.live.config import LiveConfig
from glance_say_bt.live.devices import DeviceGaze
from glance_say_bt.live.run import LiveServer
from glance_say_bt.live.specs import GazeSpec
from glance_say_bt.testing.speech import CountingRecognizer

FIXTURES = Path(__file__).parent / "fixtures" / "aria-mps-gaze"
SAMPLE = FIXTURES / "gen1_generalized_eye_gaze.rgb1408.jsonl"


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    folder = tmp_path / "session"
    folder.mkdir()
    shutil.copyfile(SAMPLE, folder / "gaze.jsonl")
    return folder


def _wait(client: httpx.Client, what: str, predicate: Any, timeout_s: float = 20.0) -> dict:
    deadline = time.monotonic() + timeout_s
    state: dict = {}
    while time.monotonic() < deadline:
        state = client.get("/state").json()
        if predicate(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}: {state.get('gaze')}, "
                         f"{state.get('errors')}")


@pytest.mark.parametrize("text", ["", "aria", "aria-replay:", "aria-stream:0",
                                  "aria-stream:x", "mouse:1", "webcam"])
def test_a_bad_gaze_spec_is_refused_naming_it(text: str) -> None:
    with pytest.raises(ValueError, match="--gaze"):
        GazeSpec.parse(text)


def test_gaze_specs_parse() -> None:
    assert GazeSpec.parse("mouse").kind == "mouse"
    spec = GazeSpec.parse("aria-replay:/data/s1")
    assert (spec.kind, spec.folder, str(spec)) == ("aria-replay", Path("/data/s1"),
                                                    "aria-replay:/data/s1")
    assert GazeSpec.parse("aria-stream:7000").port == 7000


def test_device_pixels_scale_uniformly_into_the_ego_image() -> None:
    class Fixed:
        def __init__(self, point: Any) -> None:
            self.point = point

        def gaze(self, t_s: float, ellipses: Any) -> Any:
            return self.point

    gaze = DeviceGaze(Fixed((704.0, 704.0)), label="x", from_size_px=(1408, 1408),
                      to_size_px=(640, 480))
    assert gaze.gaze(0.0, {}) == pytest.approx((320.0, 240.0))  # the centre stays centred
    gaze.source.point = (1407.0, 0.0)
    x, y = gaze.gaze(0.0, {})
    assert x == pytest.approx(320 + 703 * 480 / 1408) and y == 0.0
    gaze.source.point = (0.0, 1500.0)  # off the ego image: not looking
    assert gaze.gaze(0.0, {}) is None
    assert gaze.taken_seq == 3 and gaze.current is None


@pytest.mark.parametrize("world", ["kinematic", "sim"])
def test_a_recorded_aria_session_drives_the_live_tree(recording: Path, world: str) -> None:
    if world == "sim":
        from glance_say_bt.sim.gl import rendering_available

        ok, why = rendering_available()
        if not ok:
            pytest.skip(f"the twin's cameras need OpenGL: {why}")
    config = LiveConfig(world=world, matcher="keyword", gaze=f"aria-replay:{recording}")
    with LiveServer(config, recognizer=CountingRecognizer()) as live, \
            httpx.Client(base_url=live.url, timeout=10.0) as client:
        state = _wait(client, "the recording's gaze in the state",
                      lambda s: s["gaze"] is not None and s["gaze_seq"] > 5)
        x, y = state["gaze"]
        width, height = state["image"]
        assert 0 <= x < width and 0 <= y < height
        # the sample's pixels (x 52-796, y 638-1181 of 1408) land where the scale puts them
        assert 80 <= x <= 560 and 200 <= y <= 410, state["gaze"]
        seen = [state["gaze"]]
        for _ in range(3):
            state = _wait(client, "the gaze to move",
                          lambda s, last=seen[-1]: s["gaze"] not in (None, last))
            seen.append(state["gaze"])
        assert len({tuple(g) for g in seen}) == 4, "the recorded gaze does not move"
        refused = client.post("/gaze", json={"x": 10, "y": 10})
        assert refused.status_code == 422 and "aria-replay" in refused.json()["error"]
        assert live.session.gaze.source.counts["ok"] > 5


def test_a_gaze_device_that_goes_quiet_stops_the_arm_once_and_says_so() -> None:
    class Quiet:
        connected = True

        def gaze(self, t_s: float, ellipses: Any) -> Any:
            return (700.0, 900.0) if self.connected else None

    config = LiveConfig(world="kinematic", matcher="keyword")
    with LiveServer(config, recognizer=CountingRecognizer(), start_ticking=False) as live:
        session = live.session
        device = Quiet()
        session.gaze = DeviceGaze(device, label="aria-stream", from_size_px=(1408, 1408),
                                  to_size_px=(640, 480))
        session.step()
        device.connected = False
        for _ in range(3):
            state = session.step()
        stops = [line for line in state["dialogue"] if line["text"] == "stop"]
        assert len(stops) == 1, state["dialogue"]
        assert any("aria-stream: no gaze" in e for e in state["errors"]), state["errors"]
        device.connected = True
        state = session.step()
        assert any("the gaze is back" in e for e in state["errors"]), state["errors"]


def test_live_names_a_missing_recording_and_exits_2(tmp_path: Path, capsys) -> None:
    code = main(["live", "--world", "kinematic", "--gaze", f"aria-replay:{tmp_path / 'no'}",
                 "--port", "0", "--log", str(tmp_path / "log.jsonl")])
    assert code == 2
    out = capsys.readouterr()
    assert "no such folder" in out.out + out.err


def test_a_dry_run_franka_does_the_pick_through_the_json_window() -> None:
    config = LiveConfig(world="kinematic", matcher="keyword", robot="franky-dry-run")
    with LiveServer(config, recognizer=CountingRecognizer()) as live, \
            httpx.Client(base_url=live.url, timeout=10.0) as client:
        assert type(live.session.world.ctx.robot).__name__ == "FrankyRobot"
        # a real arm's primitives keep the slow approaches (not the twin's 0.35 m/s)
        assert live.session.world.ctx.settings["fine_speed_mps"] == 0.10
        state = client.get("/state").json()
        cx, cy = state["objects"]["cup"]["ellipse"][:2]
        for _ in range(15):
            client.post("/gaze", json={"x": cx, "y": cy})
            time.sleep(0.05)
        client.post("/say", json={"text": "pick it up"})
        _wait(client, "the question", lambda s: s["question"])
        client.post("/say", json={"text": "yes"})
        state = _wait(client, "the outcome", lambda s: s["outcomes"], timeout_s=60.0)
        assert state["outcomes"][-1]["status"] == "done", state["outcomes"]
        assert state["held"] == "cup"
        robot = live.session.world.ctx.robot
        assert robot.dry_run and any("Motion" in kind for _, kind, _ in robot.robot.motions), \
            "the dry run logs franky's motions"


def test_a_realsense_is_the_robot_view_and_its_loss_stops_the_arm(monkeypatch) -> None:
    from test_realsense_camera import SoftwarePipeline

    from glance_say_bt.devices.realsense import RealSenseCamera
    from glance_say_bt.live import session as live_session

    pipeline = SoftwarePipeline()
    monkeypatch.setattr(live_session, "build_camera", lambda spec, clock: RealSenseCamera(
        spec[1], clock=clock, pipeline_factory=lambda: pipeline))
    config = LiveConfig(world="kinematic", matcher="keyword", camera="realsense:123")
    with LiveServer(config, recognizer=CountingRecognizer()) as live, \
            httpx.Client(base_url=live.url, timeout=10.0) as client:
        for _ in range(20):
            pipeline.push(600)
            time.sleep(0.05)
        state = _wait(client, "a robot frame", lambda s: s["frames"].get("robot", 0) > 0)
        jpeg = client.get("/frame/robot.jpg")
        assert jpeg.status_code == 200 and jpeg.content[:2] == b"\xff\xd8"
        pipeline.unplugged = True  # no more frames: the camera times out after 1 s
        state = _wait(client, "the stop", lambda s: any(
            "stopped the arm" in line["text"] for line in s["dialogue"]), timeout_s=10.0)
        assert any(line["text"] == "stop" or "camera" in line["text"]
                   for line in state["dialogue"]), state["dialogue"]


# ------------------------------------------------------------------ --world/--robot/--camera
@pytest.mark.parametrize(("given", "want"), [
    ((None, None, None), ("sim", "world", "world")),
    ((None, "sim", None), ("sim", "world", "world")),
    ((None, "kinematic", "sim"), ("kinematic", "world", "world")),
    (("kinematic", "world", "world"), ("kinematic", "world", "world")),
    ((None, "franky:10.0.0.2", None), ("kinematic", "franky:10.0.0.2", "world")),
    ((None, None, "realsense:123"), ("kinematic", "world", "realsense:123")),
    ((None, "kinematic", "realsense"), ("kinematic", "world", "realsense")),
])
def test_the_issues_device_spelling_picks_the_world(given, want) -> None:
    from glance_say_bt.live.specs import resolve_world

    assert resolve_world(*given) == want


@pytest.mark.parametrize(("given", "says"), [
    (("sim", "kinematic", None), "two worlds"),
    ((None, "sim", "realsense"), "needs the kinematic world"),
    (("sim", "franky:host", None), None),  # LiveConfig refuses it (a real device, the twin)
    ((None, "bogus", None), "--robot must be one of sim, kinematic"),
    ((None, None, "webcam"), "--camera must be one of sim"),
])
def test_a_clash_of_world_and_devices_is_named(given, says) -> None:
    from glance_say_bt.live.specs import resolve_world

    if says is None:
        assert resolve_world(*given)[0] == "sim"
        return
    with pytest.raises(ValueError, match=says):
        resolve_world(*given)


def test_the_cli_says_a_clash_and_exits_2(capsys) -> None:
    assert main(["live", "--world", "sim", "--robot", "kinematic"]) == 2
    said = capsys.readouterr()
    assert "two worlds" in said.out + said.err
