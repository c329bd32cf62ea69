"""The Aria adapters on the real MPS sample: projection through projectaria-tools, the
replay gaze source on the session's clock, bad recordings, the live stream and the VRS ego
view with only the device (the receiver, the VRS file) faked, and the real root tree driven
by the real sample's gaze.

``gen1_generalized_eye_gaze.rgb1408.jsonl`` is ``glance-say gaze import`` of the real CSV with
the default calibration; :func:`test_committed_import_matches_a_fresh_import` keeps it honest
where projectaria-tools is installed, and the tree tests run on it without the extra.
"""

from __future__ import annotations

import json
import logging
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from glance_say_bt.clock import FakeClock
from glance_say_bt.devices.aria import (
    AriaEgoView,
    AriaGazeReplay,
    AriaGazeStream,
    AriaRecording,
    GazeTrack,
    import_gaze,
    ordered_track,
    read_gaze_jsonl,
    write_gaze_jsonl,
)
from glance_say_bt.devices.aria_calibration import (
    DEFAULT_CALIBRATION,
    INSTALL_HINT,
    MissingExtraError,
    check_stream_matches,
    load_rgb_camera,
    require_projectaria_tools,
)
from glance_say_bt.sim.aria import load_eye_gaze_csv

FIXTURES = Path(__file__).parent / "fixtures" / "aria-mps-gaze"
GEN1 = FIXTURES / "gen1_generalized_eye_gaze.csv"
VERGENCE = FIXTURES / "gen1_generalized_gaze_vergence.csv"
GEN2 = FIXTURES / "gen2_general_eye_gaze.csv"
IMPORTED = FIXTURES / "gen1_generalized_eye_gaze.rgb1408.jsonl"


def _aria():
    return pytest.importorskip("projectaria_tools.core", reason="the 'aria' extra")


def _track() -> GazeTrack:
    return read_gaze_jsonl(IMPORTED)


def _with_rows(track: GazeTrack, keep: np.ndarray, **changes) -> GazeTrack:
    t, xy, st = track.t_s[keep], track.xy_px[keep].copy(), track.status[keep].copy()
    for k, status in changes.get("status", {}).items():
        st[k], xy[k] = status, np.nan
    return ordered_track(t, xy, st, track.image_size_px, {"source": "edited"})


# --------------------------------------------------------------------------- projection
def test_committed_import_matches_a_fresh_import() -> None:
    _aria()
    fresh, committed = import_gaze(GEN1), _track()
    np.testing.assert_allclose(fresh.t_s, committed.t_s, atol=1e-6)
    np.testing.assert_allclose(fresh.xy_px, committed.xy_px, atol=1e-3)
    assert list(fresh.status) == list(committed.status)


def test_our_csv_reader_agrees_with_projectaria_tools_reader() -> None:
    core = _aria()
    ours = load_eye_gaze_csv(GEN1)
    theirs = core.mps.read_eyegaze(str(GEN1))
    assert len(theirs) == len(ours)
    np.testing.assert_allclose([g.yaw for g in theirs], ours.yaw_rad, atol=1e-6)
    np.testing.assert_allclose([g.pitch for g in theirs], ours.pitch_rad, atol=1e-6)
    np.testing.assert_allclose([g.tracking_timestamp.total_seconds() for g in theirs],
                               ours.timestamps_s, atol=1e-6)


def test_projection_agrees_with_the_cpf_sensor_route_of_projectaria_tools() -> None:
    core = _aria()
    cam = load_rgb_camera(upright=False)
    device = core.calibration.device_calibration_from_json_string(
        json.dumps(DEFAULT_CALIBRATION))
    T_cpf_rgb = device.get_transform_cpf_sensor("camera-rgb").to_matrix()
    g = load_eye_gaze_csv(VERGENCE)  # has a vergence depth per sample
    expected = []
    for yaw, pitch, depth in zip(g.yaw_rad, g.pitch_rad, g.depth_m, strict=True):
        p_cpf = np.asarray(core.mps.get_eyegaze_point_at_depth(yaw, pitch, depth)).ravel()
        p_cam = np.linalg.inv(T_cpf_rgb) @ np.append(p_cpf, 1.0)
        expected.append(np.asarray(cam.calib.project(p_cam[:3])).ravel())
    np.testing.assert_allclose(cam.project_gaze(g.yaw_rad, g.pitch_rad, g.depth_m),
                               expected, atol=1e-6)


def test_upright_pixels_are_the_raw_pixels_of_the_image_turned_clockwise() -> None:
    _aria()
    raw_cam, up_cam = load_rgb_camera(upright=False), load_rgb_camera()
    g = load_eye_gaze_csv(GEN1)
    for k in (0, 60, 122):
        u, v = np.round(raw_cam.project_gaze(g.yaw_rad[k:k + 1], g.pitch_rad[k:k + 1])[0])
        image = np.zeros((raw_cam.height_px, raw_cam.width_px), dtype=np.uint8)
        image[int(v), int(u)] = 255
        row, col = np.argwhere(np.rot90(image, k=-1))[0]  # how an Aria frame is shown
        x, y = np.round(up_cam.project_gaze(g.yaw_rad[k:k + 1], g.pitch_rad[k:k + 1])[0])
        assert (col, row) == (x, y)


def test_gaze_left_and_up_land_left_and_up_in_the_upright_image() -> None:
    _aria()
    cam = load_rgb_camera()
    ahead, left, up = cam.project_gaze([0.0, 0.3, 0.0], [0.0, 0.0, 0.3])  # CPF x is left
    assert left[0] < ahead[0] - 100 and abs(left[1] - ahead[1]) < 20
    assert up[1] < ahead[1] - 100 and abs(up[0] - ahead[0]) < 20


def test_all_three_real_samples_land_in_the_image() -> None:
    _aria()
    for path in (GEN1, VERGENCE, GEN2):
        report = import_gaze(path).report()
        assert report.ok == report.samples and report.outside == report.dropouts == 0


def test_a_half_size_stream_gives_about_half_the_pixels() -> None:
    _aria()
    full, half = import_gaze(GEN1), import_gaze(GEN1, load_rgb_camera(image_size_px=704))
    assert half.image_size_px == (704, 704)
    np.testing.assert_allclose(half.xy_px, full.xy_px / 2.0, atol=2.0)


# --------------------------------------------------------------------------- calibrations
def _document(**changes) -> dict:
    doc = json.loads(json.dumps(DEFAULT_CALIBRATION))
    rgb = next(c for c in doc["CameraCalibrations"] if c["Label"] == "camera-rgb")
    for key, value in changes.items():
        if key == "build":
            doc["DeviceClassInfo"]["BuildVersion"] = value
        elif key == "params":
            rgb["Projection"]["Params"] = value
        elif key == "rgb_label":
            rgb["Label"] = value
        elif key == "translation":
            rgb["T_Device_Camera"]["Translation"] = value
        elif key == "quaternion":
            rgb["T_Device_Camera"]["UnitQuaternion"] = value
        elif key == "serial":
            del rgb["SerialNumber"]
    return doc


@pytest.mark.parametrize(("changes", "message"), [
    ({"build": "Quest-9"}, "device build 'Quest-9'"),  # projectaria-tools would abort
    ({"rgb_label": "camera-rgb-2"}, "no 'camera-rgb' camera"),
    ({"params": [600.0, 700.0, 700.0]}, "15 params"),
    ({"params": [float("nan")] * 15}, "finite numbers"),
    ({"quaternion": [0.0, [0.0, 0.0, 0.0]]}, "norm 1"),  # projected all to NaN before
    ({"quaternion": [1, 2]}, r"UnitQuaternion must be \[w, \[x, y, z\]\]"),
    ({"translation": "x"}, "Translation must be 3 finite numbers"),
    ({"serial": None}, "not a device calibration projectaria-tools can read"),  # was a
    # RuntimeError out of its C++ JSON reader, a Traceback in the CLI
])
def test_a_bad_calibration_is_refused_by_name(changes: dict, message: str,
                                              tmp_path: Path) -> None:
    _aria()
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(_document(**changes)))
    with pytest.raises(ValueError, match=message) as err:
        load_rgb_camera(path)
    assert str(path) in str(err.value)


def test_not_json_and_empty_calibrations_are_refused(tmp_path: Path) -> None:
    _aria()
    for text, message in (("", "empty file"), ("{nope", "not JSON"), ("[1, 2]", "JSON object")):
        path = tmp_path / "c.json"
        path.write_text(text)
        with pytest.raises(ValueError, match=message):
            load_rgb_camera(path)


def test_an_online_calibration_record_loads_like_the_default(tmp_path: Path) -> None:
    _aria()
    record = {"tracking_timestamp_us": 148502610,
              "CameraCalibrations": DEFAULT_CALIBRATION["CameraCalibrations"]}
    path = tmp_path / "online_calibration.jsonl"
    path.write_text(json.dumps(record) + "\n" + json.dumps(record) + "\n")
    np.testing.assert_allclose(import_gaze(GEN1, load_rgb_camera(path)).xy_px,
                               import_gaze(GEN1).xy_px, atol=1e-6)


def test_a_calibration_of_another_device_is_refused_as_not_matching(tmp_path: Path) -> None:
    _aria()
    path = tmp_path / "calib.json"
    # the RGB camera turned to look backwards: the wearer's gaze cannot land in its image
    path.write_text(json.dumps(_document(quaternion=[0.0, [0.0, 1.0, 0.0]])))
    with pytest.raises(ValueError, match="does not match") as err:
        import_gaze(GEN1, load_rgb_camera(path))
    assert str(GEN1) in str(err.value) and "123 of 123" in str(err.value)


def test_a_calibration_for_another_frame_size_is_refused() -> None:
    _aria()
    cam = load_rgb_camera()
    check_stream_matches(cam, (1408, 1408, 3), "rec.vrs")
    with pytest.raises(ValueError, match=r"1408×1408 px .* 704×704 px"):
        check_stream_matches(cam, (704, 704, 3), "rec.vrs")


def test_without_the_extra_the_error_names_it(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [m for m in sys.modules if m.startswith("projectaria_tools")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "projectaria_tools", None)  # import fails
    with pytest.raises(MissingExtraError, match="aria") as err:
        require_projectaria_tools()
    assert INSTALL_HINT in str(err.value)
    with pytest.raises(MissingExtraError, match=r"glance-say-bt\[aria\]"):
        import_gaze(GEN1)


# --------------------------------------------------------------------------- the replay
def test_the_committed_import_is_the_whole_real_sample() -> None:
    track = _track()
    assert len(track) == 123 and set(track.status) == {"ok"}
    np.testing.assert_allclose(np.diff(track.t_s), 0.1, atol=1e-6)
    w, h = track.image_size_px
    assert np.all((track.xy_px >= 0) & (track.xy_px < [w, h]))


def test_replay_plays_at_real_time_on_the_session_clock() -> None:
    track = _track()
    replay = AriaGazeReplay(track)
    for k in (0, 1, 50, 122):  # the first call anchors the start: session time 10 s
        t_s = 10.0 + 0.1 * k + 0.01
        assert replay.gaze(t_s, {}) == pytest.approx(tuple(track.xy_px[k]))
    assert replay.counts["ok"] == 4 and not replay.finished


def test_replay_faster_than_real_time() -> None:
    track = _track()
    replay = AriaGazeReplay(track, speed=4.0, start_s=0.0)
    assert replay.gaze(1.0 + 1e-3, {}) == pytest.approx(tuple(track.xy_px[40]))
    assert replay.gaze(3.5, {}) is None and replay.finished  # 12.2 s played in 3.05 s
    with pytest.raises(ValueError, match="speed"):
        AriaGazeReplay(track, speed=0.0)


def test_a_looped_replay_starts_over_after_the_last_sample() -> None:
    track = _track()
    replay = AriaGazeReplay(track, start_s=0.0, loop=True)
    span_s = 123 * 0.1  # 12.2 s of samples and the last one's period
    assert replay.gaze(span_s + 0.01, {}) == pytest.approx(tuple(track.xy_px[0]))
    assert replay.gaze(span_s + 5.01, {}) == pytest.approx(tuple(track.xy_px[50]))
    assert not replay.finished and replay.counts["ended"] == 0


def test_a_gap_plays_as_no_sample_and_the_replay_resumes() -> None:
    track = _track()
    keep = np.ones(len(track), dtype=bool)
    keep[40:60] = False  # 2 s without samples, as a lost stretch of the recording
    gappy = _with_rows(track, keep)
    assert gappy.report().gaps == 1 and gappy.report().longest_gap_s == pytest.approx(2.1)
    replay = AriaGazeReplay(gappy, start_s=0.0)
    assert replay.gaze(3.95, {}) is not None  # sample 39
    assert all(replay.gaze(t, {}) is None for t in np.arange(4.2, 5.95, 0.1))
    assert replay.counts["gap"] == 18
    assert replay.gaze(6.01, {}) == pytest.approx(tuple(track.xy_px[60]))


def test_dropouts_and_out_of_image_samples_play_as_none_with_counts() -> None:
    track = _track()
    edited = _with_rows(track, np.ones(len(track), dtype=bool),
                        status={10: "dropout", 11: "dropout", 20: "outside"})
    replay = AriaGazeReplay(edited, start_s=0.0)
    got = [replay.gaze(0.1 * k + 0.01, {}) for k in range(len(track))]
    assert [k for k, g in enumerate(got) if g is None] == [10, 11, 20]
    assert replay.counts == {"ok": 120, "dropout": 2, "outside": 1, "gap": 0, "before": 0,
                             "ended": 0, "no_pose": 0}
    report = edited.report()
    assert (report.dropouts, report.outside, report.ok) == (2, 1, 120)


def test_reordered_rows_are_sorted_with_a_warning(tmp_path: Path,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    lines = IMPORTED.read_text().splitlines()
    body = lines[1:]
    body[30], body[31] = body[31], body[30]
    body[70:75] = body[70:75][::-1]
    body.insert(90, body[89])  # a repeated timestamp
    path = tmp_path / "shuffled.jsonl"
    path.write_text("\n".join([lines[0], *body]) + "\n")
    with caplog.at_level(logging.WARNING, logger="glance_say_bt.devices.aria"):
        track = read_gaze_jsonl(path)
    assert "out of time order" in caplog.text and "repeated timestamps" in caplog.text
    assert (track.reordered, track.duplicates) == (5, 1)
    original = _track()
    np.testing.assert_allclose(track.t_s, original.t_s)
    np.testing.assert_allclose(track.xy_px, original.xy_px)


def test_write_then_read_keeps_the_track(tmp_path: Path) -> None:
    track = _with_rows(_track(), np.ones(123, dtype=bool), status={5: "dropout"})
    write_gaze_jsonl(track, tmp_path / "g.jsonl")
    back = read_gaze_jsonl(tmp_path / "g.jsonl")
    np.testing.assert_allclose(back.xy_px, track.xy_px, atol=1e-3)
    assert list(back.status) == list(track.status)


@pytest.mark.parametrize(("line", "message"), [
    ('{"t_s": "soon", "xy_px": [1, 2], "status": "ok"}', "line 2: t_s must be"),
    ('{"t_s": 1.0, "xy_px": [1, 2], "status": "blink"}', "line 2: status must be"),
    ('{"t_s": 1.0, "xy_px": "here", "status": "ok"}', "line 2: xy_px must be"),
    ('{"t_s": 1.0, "xy_px": [1, NaN], "status": "ok"}', "line 2: xy_px must be finite"),
    ("not json", "line 2: not JSON"),
])
def test_a_bad_gaze_jsonl_line_is_refused_by_line_and_field(line: str, message: str,
                                                            tmp_path: Path) -> None:
    path = tmp_path / "g.jsonl"
    path.write_text(IMPORTED.read_text().splitlines()[0] + "\n" + line + "\n")
    with pytest.raises(ValueError, match=message):
        read_gaze_jsonl(path)


def test_a_file_that_is_no_gaze_jsonl_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "g.jsonl"
    path.write_text('{"t_s": 1.0}\n')
    with pytest.raises(ValueError, match="header with format"):
        read_gaze_jsonl(path)


def test_a_recording_folder_is_found_with_personalized_gaze_first(tmp_path: Path) -> None:
    (tmp_path / "mps" / "eye_gaze").mkdir(parents=True)
    for name in ("general_eye_gaze.csv", "personalized_eye_gaze.csv"):
        (tmp_path / "mps" / "eye_gaze" / name).write_text(GEN2.read_text())
    (tmp_path / "rec.vrs").write_bytes(b"")
    rec = AriaRecording.find(tmp_path)
    assert rec.gaze.name == "personalized_eye_gaze.csv" and rec.vrs == tmp_path / "rec.vrs"
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"no gaze\.jsonl or MPS eye-gaze CSV"):
        AriaRecording.find(tmp_path / "empty")
    with pytest.raises(ValueError, match="no such folder"):
        AriaRecording.find(tmp_path / "missing")


# --------------------------------------------------------------------------- the tree
def _session(gaze, command_at_s: float, command: str):
    from glance_say_bt.dialogue.io import ScriptedDialogue
    from glance_say_bt.primitives.context import PrimitiveContext
    from glance_say_bt.robot.kinematic import KinematicRobot
    from glance_say_bt.testing import EgoView, MockScene
    from glance_say_bt.trees.root import Session

    clock, scene = FakeClock(), MockScene.standard()
    robot = KinematicRobot(scene)
    dialogue = ScriptedDialogue(clock, script=[(command_at_s, command)], replies=["no"])
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, EgoView(), gaze,
                             matcher="keyword")
    return session, dialogue, EgoView().project(scene)


def test_the_real_sample_drives_the_root_tree_through_the_import_path() -> None:
    from glance_say_bt.trees import keys

    track = _track()
    replay = AriaGazeReplay(track)
    session, dialogue, ellipses = _session(replay, 11.0, "push it 10 cm left")
    fed = []
    session.on_tick.append(lambda s: fed.append(s.blackboard(keys.GAZE)))
    for _ in range(int(11.0 * session.rate_hz) + 2):
        session.tick()
    session.close()
    # the tree's gaze is the recording's pixels, sample by sample, at 10 Hz
    seen = {tuple(np.round(g, 3)) for g in fed if g is not None}
    played = track.t_s - track.t_s[0] <= 11.2  # the session ran 11.1 s
    recorded = {tuple(np.round(p, 3)) for p in track.xy_px[played]}
    assert seen <= recorded and len(seen) >= 100
    # the object offered for "it" is the one the wearer's gaze dwelt in most
    dwell = Counter(k for p in track.xy_px[track.t_s - track.t_s[0] < 11.0]
                    for k, e in ellipses.items() if e.contains(tuple(p)))
    most = dwell.most_common(1)[0][0]
    said = [t for _, t in dialogue.said]
    assert said and said[0].startswith("Shall I push the ") and most in said[0], (said, dwell)
    assert replay.counts["ok"] >= 100 and session.errors == []


def test_a_recording_that_ends_leaves_the_tree_without_gaze_and_running() -> None:
    from glance_say_bt.trees import keys

    track = _track()
    keep = track.t_s - track.t_s[0] < 1.0  # the wearer's first second only
    replay = AriaGazeReplay(_with_rows(track, keep))
    session, _dialogue, _ = _session(replay, 9.0, "push it 10 cm left")
    fed = []
    session.on_tick.append(lambda s: fed.append(s.blackboard(keys.GAZE)))
    for _ in range(int(9.5 * session.rate_hz)):
        session.tick()
    session.close()
    assert replay.finished and replay.counts["ended"] > 50
    assert session.errors == []
    assert all(g is None for g in fed[30:])  # no stale pixel after the recording's end


# --------------------------------------------------------------------------- live stream
class FakeReceiver:
    """``aria.stream_receiver.StreamReceiver``'s calls that the adapter makes."""

    def __init__(self) -> None:
        self.callbacks: dict[str, object] = {}
        self.running = False

    def register_eye_gaze_callback(self, cb) -> None:
        self.callbacks["gaze"] = cb

    def register_device_calib_callback(self, cb) -> None:
        self.callbacks["calib"] = cb

    def start_server(self) -> None:
        self.running = True

    def stop_server(self) -> None:
        self.running = False


def _eye_gaze(core, yaw: float, pitch: float, depth: float = 1.0):
    g = core.mps.EyeGaze()  # the type the SDK's callback hands over
    g.yaw, g.pitch, g.depth = yaw, pitch, depth
    return g


def test_streamed_gaze_is_projected_read_once_and_times_out() -> None:
    core = _aria()
    clock, receiver = FakeClock(), FakeReceiver()
    stream = AriaGazeStream(clock, receiver=receiver, timeout_s=0.5)
    stream.start()
    assert receiver.running and stream.gaze(0.0, {}) is None
    receiver.callbacks["gaze"](_eye_gaze(core, 0.1, 0.0))
    assert stream.counts["no_calibration"] == 1  # no camera before the stream's calibration
    device = core.calibration.device_calibration_from_json_string(
        json.dumps(DEFAULT_CALIBRATION))
    receiver.callbacks["calib"](device)
    receiver.callbacks["gaze"](_eye_gaze(core, 0.1, 0.0))
    assert stream.sample_waiting() and stream.connected
    expected = stream.camera.project_gaze([0.1], [0.0])[0]
    assert stream.gaze(clock.now_s(), {}) == pytest.approx(tuple(expected))
    assert not stream.sample_waiting()
    clock.advance(0.6)  # the glasses went out of range
    assert not stream.connected and stream.gaze(clock.now_s(), {}) is None
    receiver.callbacks["gaze"](_eye_gaze(core, float("nan"), 0.0))  # back, in a blink
    assert stream.connected and stream.gaze(clock.now_s(), {}) is None
    assert stream.counts["dropout"] == 1
    receiver.callbacks["gaze"](object())  # not an EyeGaze: counted, the SDK thread lives
    receiver.callbacks["calib"](object())  # not a DeviceCalibration: kept, camera stays
    assert stream.counts["malformed"] == 1 and stream.calibration_error is not None
    assert stream.camera is not None
    stream.stop()
    assert not receiver.running


def test_streaming_without_the_sdk_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "aria", None)
    with pytest.raises(MissingExtraError, match=r"glance-say-bt\[aria-stream\]"):
        AriaGazeStream(FakeClock()).start()


# --------------------------------------------------------------------------- VRS ego view
class FakeImage:
    def __init__(self, array: np.ndarray) -> None:
        self.array = array

    def to_numpy_array(self) -> np.ndarray:
        return self.array


class FakeVrs:
    """A ``VrsDataProvider``'s calls the ego view makes, on frames made here."""

    def __init__(self, core, size_px: int = 1408, frame_px: int | None = None) -> None:
        self.core, self.size_px = core, size_px
        self.frame_px = frame_px or size_px
        self.queries: list[int] = []

    def get_stream_id_from_label(self, label: str):
        return self.core.stream_id.StreamId("214-1") if label == "camera-rgb" else None

    def get_image_configuration(self, stream_id):
        config = self.core.sensor_data.ImageConfigRecord()
        config.image_width = config.image_height = self.size_px
        return config

    def get_device_calibration(self):
        return self.core.calibration.device_calibration_from_json_string(
            json.dumps(DEFAULT_CALIBRATION))

    def get_first_time_ns(self, stream_id, domain) -> int:
        return 148_500_000_000

    def get_image_data_by_time_ns(self, stream_id, t_ns, domain, options):
        self.queries.append(t_ns)
        frame = np.zeros((self.frame_px, self.frame_px, 3), dtype=np.uint8)
        frame[0, -1] = 255  # raw top-right: the upright image's bottom-right
        return FakeImage(frame), None


class RecordingPipeline:
    def __init__(self) -> None:
        self.frames: list[tuple[float, np.ndarray]] = []

    def process(self, image, t_s):
        from glance_say_bt.camera import Ellipse
        from glance_say_bt.perception.ego_pipeline import EgoFrame

        self.frames.append((t_s, image))
        return EgoFrame(t_s, {"cup": Ellipse(700.0, 700.0, 40.0, 30.0)})


def test_vrs_frames_play_on_the_session_clock_upright_through_the_pipeline() -> None:
    core = _aria()
    from projectaria_tools.core import stream_id  # noqa: F401  (FakeVrs uses the real type)

    clock, vrs, pipeline = FakeClock(2.0), FakeVrs(core), RecordingPipeline()
    view = AriaEgoView(None, pipeline, clock, provider=vrs, speed=2.0)
    assert view.camera.image_size_px == (1408, 1408)
    assert set(view.project(object())) == {"cup"}
    clock.advance(0.5)
    view.project(object())
    assert vrs.queries == [148_500_000_000, 148_500_000_000 + 1_000_000_000]  # 2× speed
    _t, image = pipeline.frames[-1]
    assert image[-1, -1, 0] == 255 and image[0, -1, 0] == 0  # turned clockwise


def test_vrs_frames_of_another_size_than_the_calibration_are_refused() -> None:
    core = _aria()
    with pytest.raises(ValueError, match="for 704×704 px RGB frames"):
        AriaEgoView(None, RecordingPipeline(), FakeClock(), provider=FakeVrs(core),
                    camera=load_rgb_camera(image_size_px=704))
    view = AriaEgoView(None, RecordingPipeline(), FakeClock(),
                       provider=FakeVrs(core, frame_px=704))
    with pytest.raises(ValueError, match="704×704 px"):
        view.project(object())
    with pytest.raises(ValueError, match="no such VRS file"):
        AriaEgoView("/nonexistent/rec.vrs", RecordingPipeline(), FakeClock())
