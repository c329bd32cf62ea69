"""``glance-say live --robot franky:HOST --camera realsense``: before the tree starts, the
Franka carries the RealSense around the table and the tree's scene graph becomes what the
camera saw (poses, boxes, on/in from the clouds; names from ``--scene``). Only the devices
are faked: franky's connection by the dry-run arm (franky's real motion types), the
camera's pipeline by pyrealsense2's own software device, whose depth a ray caster makes
of the kinematic ``standard`` table seen from where the camera is."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pyrealsense2", reason="pyrealsense2 is the [realsense] extra")
pytest.importorskip("franky", reason="franky-control is the [franka] extra")

from test_realsense_camera import SoftwarePipeline, intrinsics
from test_realsense_look_around import render_depth_mm

from glance_say_bt.cli import main
from glance_say_bt.devices import franky_dry, franky_robot
from glance_say_bt.devices.realsense import RealSenseCamera
from glance_say_bt.live import devices as live_devices
from glance_say_bt.live import session as live_session
from glance_say_bt.live.config import LiveConfig
from glance_say_bt.sim.mock_scenes import MockScene
from glance_say_bt.testing.speech import CountingRecognizer


def table_boxes() -> tuple:
    """The ``standard`` scene's objects as the boxes the ray caster draws."""
    return tuple((o.id, o.pose.pos_m[0], o.pose.pos_m[1], o.pose.pos_m[2] - o.size_m[2] / 2,
                  *o.size_m) for o in MockScene.standard().objects())


@pytest.fixture
def devices(monkeypatch):
    """The Franka at any host is the dry-run arm; the RealSense renders the table from the
    pose the look-around gives it; no wall time passes between viewpoints."""
    intr = intrinsics(160, 120)
    intr.fx = intr.fy = 125.0
    holder: dict = {}
    boxes = table_boxes()
    pipe = SoftwarePipeline(intr, render=lambda: render_depth_mm(holder["cam"], intr, boxes))

    def build_camera(spec, clock):
        holder["cam"] = RealSenseCamera(spec[1], width=160, height=120, clock=clock,
                                        pipeline_factory=lambda: pipe)
        return holder["cam"]

    monkeypatch.setattr(franky_robot, "connect_franky",
                        lambda fr, host, cfg: franky_dry.dry_run_connection(fr, cfg.home_q))
    monkeypatch.setattr(live_session, "build_camera", build_camera)
    monkeypatch.setattr(live_devices, "_sleep", lambda dt_s: None)
    return pipe


def test_the_live_tree_plans_on_what_the_realsense_saw(devices) -> None:
    config = LiveConfig(world="kinematic", matcher="keyword", robot="franky:172.16.0.2",
                        camera="realsense:123", scene="standard")
    live = live_session.LiveSession(config, recognizer=CountingRecognizer()).setup()
    try:
        assert live.workspace is not None
        scene = live.world.ctx.scene
        truth = {o.id: o for o in MockScene.standard().objects()}
        got = {o.id: o for o in scene.objects()}
        assert set(got) == set(truth), sorted(got)
        for oid, obj in got.items():
            assert obj.attributes["source"] == "perception", oid
            assert np.asarray(obj.pose.pos_m[:2]) == pytest.approx(
                np.asarray(truth[oid].pose.pos_m[:2]), abs=0.015), oid
            assert scene.relation_of(oid) == ("on", "table"), oid
        robot = live.world.ctx.robot
        assert robot.ee_pose().distance_m(robot.home_pose) < 0.01  # home before the tree
        assert len(robot.robot.motions) >= 8  # it drove to the viewpoints (logged motions)
        assert live.device_watch is not None and "camera" in live.device_watch.devices
    finally:
        live.close()


def test_a_dry_run_or_the_ideal_arm_does_not_look_around(devices) -> None:
    config = LiveConfig(world="kinematic", matcher="keyword", robot="franky-dry-run",
                        camera="realsense:123")
    live = live_session.LiveSession(config, recognizer=CountingRecognizer()).setup()
    try:
        assert live.workspace is None
        assert all("source" not in o.attributes for o in live.world.ctx.scene.objects())
    finally:
        live.close()


def test_a_look_around_that_sees_nothing_is_said_and_exits_2(devices, tmp_path, capsys) -> None:
    devices.render = None
    devices.unplugged = True  # started, then no frame ever comes
    devices.start = lambda config: None
    code = main(["live", "--world", "kinematic", "--robot", "franky:172.16.0.2",
                 "--camera", "realsense:123", "--port", "0",
                 "--log", str(tmp_path / "log.jsonl")])
    out = capsys.readouterr()
    assert code == 2, out.out + out.err
    assert "look-around failed" in out.out and "no frame" in out.out
    assert "Traceback" not in out.out + out.err


def test_the_hand_eye_calibration_is_what_the_look_around_uses(devices, tmp_path,
                                                              monkeypatch) -> None:
    """``hand_eye`` reaches the look-around as its ``tcp_T_camera`` (the fake camera renders
    from wherever the look-around puts it, so the table alone cannot tell)."""
    from glance_say_bt.devices import look_around as look_module

    m = look_module.default_tcp_T_camera().as_matrix()
    m[:3, 3] += m[:3, 2] * 0.03  # 3 cm further along the optical axis than the bracket
    path = tmp_path / "hand_eye.json"
    path.write_text(json.dumps(m.tolist()))
    seen: list = []
    real = look_module.look_around

    def spy(robot, camera, wait, **kw):
        seen.append(kw.get("tcp_T_camera"))
        return real(robot, camera, wait, **kw)

    monkeypatch.setattr(look_module, "look_around", spy)
    config = LiveConfig(world="kinematic", matcher="keyword", robot="franky:172.16.0.2",
                        camera="realsense:123", scene="standard", hand_eye=path)
    live = live_session.LiveSession(config, recognizer=CountingRecognizer()).setup()
    live.close()
    assert len(seen) == 1 and seen[0] is not None
    assert np.allclose(seen[0].as_matrix(), m, atol=1e-9)
