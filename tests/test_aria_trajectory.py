"""Head pose from the MPS closed-loop trajectory, and gaze reprojected with it into the RGB
frame shown (glance_say_bt.devices.aria_trajectory, AriaGazeReplay(trajectory=...)).

A synthetic head that turns and walks at constant rates, sampled at 5 Hz, gives the answer
in closed form at any time (Slerp and linear interpolation are exact for it); the real
sample's trajectory (``gen1_closed_loop_trajectory.20hz.csv``, the same recording as the
gaze sample) is read against projectaria-tools' own reader and replayed with the gaze."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from glance_say_bt.devices.aria import (
    AriaGazeReplay,
    AriaRecording,
    import_gaze,
    ordered_track,
    read_gaze_jsonl,
    write_gaze_jsonl,
)
from glance_say_bt.devices.aria_trajectory import HeadTrajectory, find_trajectory

FIXTURES = Path(__file__).parent / "fixtures" / "aria-mps-gaze"
GEN1 = FIXTURES / "gen1_generalized_eye_gaze.csv"
TRAJECTORY = FIXTURES / "gen1_closed_loop_trajectory.20hz.csv"
OMEGA_RADPS = 0.8  # the synthetic head turns about world z at this rate ...
VELOCITY_MPS = np.array([0.3, -0.1, 0.0])  # ... while it walks at this velocity
R0 = Rotation.from_euler("xyz", [-90.0, 0.0, -90.0], degrees=True)  # device z forward, level


def _aria():
    return pytest.importorskip("projectaria_tools.core", reason="the 'aria' extra")


def _camera():
    _aria()
    from glance_say_bt.devices.aria_calibration import load_rgb_camera

    return load_rgb_camera()


def true_world_T_device(t_s: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = (Rotation.from_euler("z", OMEGA_RADPS * t_s) * R0).as_matrix()
    m[:3, 3] = np.array([0.1, 0.2, 1.6]) + VELOCITY_MPS * t_s
    return m


def synthetic_trajectory(rate_hz: float = 5.0, end_s: float = 3.0) -> HeadTrajectory:
    t = np.arange(0.0, end_s + 1e-9, 1.0 / rate_hz)
    return HeadTrajectory.from_poses(t, [true_world_T_device(x) for x in t], max_gap_s=0.5)


def test_the_pose_between_samples_is_slerped_and_linearly_interpolated() -> None:
    traj = synthetic_trajectory()
    for t in (0.07, 0.5, 1.13, 2.99):
        np.testing.assert_allclose(traj.world_T_device(t), true_world_T_device(t), atol=1e-9)
    assert traj.world_T_device(-0.01) is None and traj.world_T_device(3.01) is None


def test_a_hole_in_the_trajectory_has_no_pose() -> None:
    t = np.array([0.0, 0.1, 0.2, 1.2, 1.3])
    traj = HeadTrajectory.from_poses(t, [true_world_T_device(x) for x in t], max_gap_s=0.2)
    assert traj.world_T_device(0.15) is not None
    assert traj.world_T_device(0.7) is None  # lost tracking: not interpolated over


def _synthetic_track(camera, times_s: np.ndarray, yaw: float = 0.15, pitch: float = -0.25):
    points = camera.gaze_points_cpf(np.full(len(times_s), yaw), np.full(len(times_s), pitch),
                                    np.full(len(times_s), 0.8))
    xy = camera.project_cpf(points)
    return ordered_track(times_s, xy, np.array(["ok"] * len(times_s)), camera.image_size_px,
                         {"source": "synthetic"}, points_cpf_m=points)


def test_gaze_is_reprojected_into_the_frame_taken_at_another_time() -> None:
    """The gaze point at the sample's time, carried through the world into the CPF at the
    frame's time, is where the closed-form head pose puts it; the head turned ~3° in the
    70 ms between, so the pixel moves by tens of pixels."""
    camera = _camera()
    T_device_cpf = camera.T_device_cpf
    times = np.arange(0.05, 2.0, 0.1)
    track = _synthetic_track(camera, times)
    frame = {"t_s": None}
    replay = AriaGazeReplay(track, start_s=0.0, recording_start_s=0.0,
                            trajectory=synthetic_trajectory(), camera=camera,
                            frame_time_s=lambda: frame["t_s"])
    shifts = []
    for k, t_g in enumerate(times):
        t_f = t_g + 0.07  # between two trajectory samples, and after the gaze sample
        frame["t_s"] = t_f
        got = replay.gaze(t_g + 0.01, {})  # the session is at the sample's time + 10 ms
        world = true_world_T_device(t_g) @ T_device_cpf @ np.append(track.points_cpf_m[k], 1)
        in_frame = np.linalg.inv(true_world_T_device(t_f) @ T_device_cpf) @ world
        expected = camera.project_cpf(in_frame[None, :3])[0]
        assert got == pytest.approx(tuple(expected), abs=1e-6)
        shifts.append(float(np.hypot(*(np.asarray(got) - track.xy_px[k]))))
    assert min(shifts) > 10.0, shifts  # the reprojection did something
    assert replay.counts["ok"] == len(times)


def test_without_a_frame_time_the_gaze_is_reprojected_to_the_recording_time_now() -> None:
    camera = _camera()
    times = np.arange(0.05, 2.0, 0.1)
    track = _synthetic_track(camera, times)
    replay = AriaGazeReplay(track, start_s=0.0, recording_start_s=0.0,
                            trajectory=synthetic_trajectory(), camera=camera)
    assert replay.gaze(0.05, {}) == pytest.approx(tuple(track.xy_px[0]), abs=1e-6)  # same time
    moved = replay.gaze(0.12, {})  # 70 ms after the sample: the head has turned since
    assert np.hypot(*(np.asarray(moved) - track.xy_px[0])) > 10.0


def test_a_sample_or_frame_outside_the_trajectory_reads_as_no_sample() -> None:
    camera = _camera()
    track = _synthetic_track(camera, np.arange(0.05, 4.0, 0.1))  # the head pose ends at 3 s
    replay = AriaGazeReplay(track, start_s=0.0, recording_start_s=0.0,
                            trajectory=synthetic_trajectory(), camera=camera)
    assert replay.gaze(3.5, {}) is None and replay.counts["no_pose"] == 1
    assert replay.gaze(1.0, {}) is not None


def test_a_trajectory_of_another_recording_is_refused() -> None:
    camera = _camera()
    track = _synthetic_track(camera, np.arange(100.05, 102.0, 0.1))
    with pytest.raises(ValueError, match="covers none of the gaze samples"):
        AriaGazeReplay(track, trajectory=synthetic_trajectory(), camera=camera)


def test_a_track_without_cpf_points_is_refused_for_reprojection() -> None:
    camera = _camera()
    track = _synthetic_track(camera, np.arange(0.05, 2.0, 0.1))
    bare = ordered_track(track.t_s, track.xy_px, track.status, track.image_size_px,
                         {"source": "old.jsonl"})
    with pytest.raises(ValueError, match=r"old\.jsonl.*no CPF gaze points"):
        AriaGazeReplay(bare, trajectory=synthetic_trajectory(), camera=camera)


@pytest.mark.parametrize("edit,match", [
    (lambda h, r: (h.replace("qw_world_device", "qw"), r), "no column qw_world_device"),
    (lambda h, r: (h, [r[0].replace(",0.000292,", ",abc,", 1), *r[1:]]),
     r"line 2: tx_world_device must be a number, got 'abc'"),
    (lambda h, r: (h, r[:1]), "1 poses"),
])
def test_a_bad_trajectory_file_is_refused_naming_the_problem(tmp_path, edit, match) -> None:
    header, *rows = TRAJECTORY.read_text().splitlines()
    header, rows = edit(header, rows)
    bad = tmp_path / "closed_loop_trajectory.csv"
    bad.write_text("\n".join([header, *rows]) + "\n")
    with pytest.raises(ValueError, match=match):
        HeadTrajectory.from_csv(bad)


def test_a_quaternion_that_is_not_unit_is_refused() -> None:
    t = np.array([0.0, 0.1])
    with pytest.raises(ValueError, match="pose 2: quaternion norm"):
        HeadTrajectory(t, np.zeros((2, 3)), np.array([[0, 0, 0, 1.0], [0, 0, 0, 2.0]]))


def test_rows_out_of_order_are_sorted() -> None:
    header, *rows = TRAJECTORY.read_text().splitlines()
    ordered = HeadTrajectory.from_csv(TRAJECTORY)
    path = Path(pytest.importorskip("tempfile").mkdtemp()) / "t.csv"
    path.write_text("\n".join([header, rows[1], rows[0], *rows[2:]]) + "\n")
    shuffled = HeadTrajectory.from_csv(path)
    np.testing.assert_array_equal(shuffled.t_s, ordered.t_s)
    shutil.rmtree(path.parent)


# ------------------------------------------------------------------ the real recording
def test_our_trajectory_reader_agrees_with_projectaria_tools() -> None:
    core = _aria()
    ours = HeadTrajectory.from_csv(TRAJECTORY)
    theirs = core.mps.read_closed_loop_trajectory(str(TRAJECTORY))
    assert len(theirs) == len(ours.t_s) == 231
    np.testing.assert_allclose([p.tracking_timestamp.total_seconds() for p in theirs],
                               ours.t_s, atol=1e-6)
    for k in (0, 100, 230):
        np.testing.assert_allclose(theirs[k].transform_world_device.to_matrix(),
                                   ours.world_T_device(ours.t_s[k]), atol=1e-6)


def test_the_real_sample_replays_reprojected_with_its_head_trajectory() -> None:
    """The real gaze with its real trajectory: at a sample's own time the pixel is the
    import's; 90 ms later the wearer's head motion moves it (median ~21 px, at most ~63 px
    here); the samples before the trajectory starts (0.7 s) and after it ends have no pose."""
    _aria()
    traj = HeadTrajectory.from_csv(TRAJECTORY)
    plain = import_gaze(GEN1)
    same = AriaGazeReplay.from_file(GEN1, trajectory=traj, start_s=0.0)
    assert same.gaze(0.7, {}) == pytest.approx(tuple(plain.xy_px[7]), abs=1e-6)  # 149.2026 s
    replay = AriaGazeReplay.from_file(GEN1, trajectory=traj, start_s=0.0)
    shifts, covered = [], 0
    for k in range(len(plain)):
        got = replay.gaze(k * 0.1 + 0.09, {})
        t_g, t_f = plain.t_s[k], plain.t_s[k] + 0.09
        if traj.world_T_device(t_g) is not None and traj.world_T_device(t_f) is not None:
            covered += 1
            assert got is not None
            shifts.append(float(np.hypot(*(np.asarray(got) - plain.xy_px[k]))))
        else:
            assert got is None
    assert replay.counts["no_pose"] == len(plain) - covered == 10
    assert 5.0 < float(np.median(shifts)) < 60.0 and max(shifts) < 120.0


def test_the_jsonl_keeps_the_cpf_points_for_reprojection(tmp_path) -> None:
    _aria()
    track = import_gaze(GEN1)
    out = tmp_path / "gaze.jsonl"
    write_gaze_jsonl(track, out)
    back = read_gaze_jsonl(out)
    np.testing.assert_allclose(back.points_cpf_m, track.points_cpf_m, atol=1e-6)
    committed = read_gaze_jsonl(FIXTURES / "gen1_generalized_eye_gaze.rgb1408.jsonl")
    np.testing.assert_allclose(committed.points_cpf_m, track.points_cpf_m, atol=1e-6)


def test_a_recording_folder_finds_its_trajectory_and_the_live_replay_uses_it(tmp_path) -> None:
    _aria()
    from glance_say_bt.clock import FakeClock
    from glance_say_bt.live.devices import build_device_gaze
    from glance_say_bt.live.specs import GazeSpec

    (tmp_path / "mps" / "eye_gaze").mkdir(parents=True)
    (tmp_path / "mps" / "slam").mkdir()
    shutil.copy(GEN1, tmp_path / "mps" / "eye_gaze" / "general_eye_gaze.csv")
    assert AriaRecording.find(tmp_path).trajectory is None
    shutil.copy(TRAJECTORY, tmp_path / "mps" / "slam" / "closed_loop_trajectory.csv")
    assert find_trajectory(tmp_path) == tmp_path / "mps" / "slam" / "closed_loop_trajectory.csv"
    gaze = build_device_gaze(GazeSpec.parse(f"aria-replay:{tmp_path}"), FakeClock(), (640, 480))
    assert gaze.source.trajectory is not None
    for k in range(20):
        gaze.gaze(k * 0.1, {})
    assert gaze.source.counts["no_pose"] == 7 and gaze.source.counts["ok"] == 13


def test_the_gaze_follows_the_vrs_frame_the_ego_view_shows() -> None:
    """The ego view keeps the device time of the frame it took (projectaria-tools'
    ``ImageDataRecord.capture_timestamp_ns``); the replay reprojects the gaze into it."""
    core = _aria()
    from test_aria_devices import FakeVrs, RecordingPipeline

    from glance_say_bt.clock import FakeClock
    from glance_say_bt.devices.aria import AriaEgoView
    from glance_say_bt.devices.aria_trajectory import reproject_cpf

    class FramesAt10Hz(FakeVrs):
        """Frames every 100 ms at device times ending in 37 ms (the closest is returned)."""

        def get_image_data_by_time_ns(self, stream_id, t_ns, domain, options):
            image, _ = super().get_image_data_by_time_ns(stream_id, t_ns, domain, options)
            record = core.sensor_data.ImageDataRecord()
            record.capture_timestamp_ns = round((t_ns - 37e6) / 1e8) * 100_000_000 + 37_000_000
            return image, record

    clock = FakeClock(0.0)
    traj = HeadTrajectory.from_csv(TRAJECTORY)
    view = AriaEgoView(None, RecordingPipeline(), clock, provider=FramesAt10Hz(core),
                       recording_start_s=150.0)
    replay = AriaGazeReplay.from_file(GEN1, trajectory=traj, recording_start_s=150.0,
                                      frame_time_s=view.frame_time_s)
    for step in range(30):
        clock.advance(0.033)
        view.project(object())
        got = replay.gaze(clock.now_s(), {})
        t_rec = 150.0 + clock.now_s() - replay.start_s
        k = int(np.searchsorted(replay.track.t_s, t_rec, side="right")) - 1
        t_frame = view.frame_time_s()
        assert round(t_frame * 1000) % 100 == 37, t_frame
        moved = reproject_cpf(replay.track.points_cpf_m[k], replay.track.t_s[k], t_frame,
                              traj, replay.camera.T_device_cpf)
        assert got == pytest.approx(tuple(replay.camera.project_cpf(moved[None])[0]),
                                    abs=1e-6), step


def test_a_gaze_jsonl_with_a_trajectory_plays_without_the_extra_and_says_so(
        tmp_path, monkeypatch, caplog) -> None:
    import logging
    import sys

    from glance_say_bt.clock import FakeClock
    from glance_say_bt.live.devices import build_device_gaze
    from glance_say_bt.live.specs import GazeSpec

    shutil.copy(FIXTURES / "gen1_generalized_eye_gaze.rgb1408.jsonl", tmp_path / "gaze.jsonl")
    shutil.copy(TRAJECTORY, tmp_path / "closed_loop_trajectory.csv")
    monkeypatch.setitem(sys.modules, "projectaria_tools", None)
    with caplog.at_level(logging.WARNING):
        gaze = build_device_gaze(GazeSpec.parse(f"aria-replay:{tmp_path}"), FakeClock(),
                                 (640, 480))
    assert gaze.source.trajectory is None
    assert "head trajectory is not used" in caplog.text and "[aria]" in caplog.text
    assert gaze.gaze(0.0, {}) is not None
