"""``live --hand-eye FILE``: the RealSense's hand-eye calibration is read, checked (a rigid
transform in metres, or refused naming the file and the fault) and used by the look-around."""

from __future__ import annotations

import json

import numpy as np
import pytest

from glance_say_bt.devices.look_around import default_tcp_T_camera, load_hand_eye
from glance_say_bt.live.config import LiveConfig


def _write(tmp_path, data, name="hand_eye.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_a_matrix_or_a_keyed_matrix_loads(tmp_path) -> None:
    m = default_tcp_T_camera().as_matrix()
    for data in (m.tolist(), {"tcp_T_camera": m.tolist()}):
        pose = load_hand_eye(_write(tmp_path, data))
        assert np.allclose(pose.as_matrix(), m, atol=1e-9)


@pytest.mark.parametrize(("data", "says"), [
    ("{not json", "not JSON"),
    ({"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}, 'no "tcp_T_camera"'),
    ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "4x4"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, "x"]], "4x4 matrix of numbers"),
    ([[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "not a rigid transform"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 2]], "not a rigid transform"),
    ([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "not a rigid transform"),
    ([[1, 0, 0, 50], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "millimetres"),
    ([[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "finite"),
])
def test_a_bad_calibration_is_refused_naming_the_fault(tmp_path, data, says) -> None:
    text = data if isinstance(data, str) else json.dumps(data)  # NaN as JSON's NaN
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=says) as err:
        load_hand_eye(path)
    assert str(path) in str(err.value)


def test_a_missing_file_is_named(tmp_path) -> None:
    with pytest.raises(ValueError, match="cannot read"):
        load_hand_eye(tmp_path / "nope.json")


def test_live_config_checks_the_file_and_wants_a_device_camera(tmp_path) -> None:
    bad = _write(tmp_path, [[1, 0], [0, 1]])
    with pytest.raises(ValueError, match="4x4"):
        LiveConfig(world="kinematic", camera="realsense", hand_eye=bad)
    good = _write(tmp_path, default_tcp_T_camera().as_matrix().tolist(), "good.json")
    with pytest.raises(ValueError, match="--camera realsense"):
        LiveConfig(world="kinematic", hand_eye=good)
    assert LiveConfig(world="kinematic", camera="realsense", hand_eye=good).hand_eye == good


def test_the_cli_says_a_bad_calibration_and_exits_2(tmp_path, capsys) -> None:
    from glance_say_bt.cli import main

    bad = _write(tmp_path, "{not json")
    assert main(["live", "--camera", "realsense", "--hand-eye", str(bad)]) == 2
    said = capsys.readouterr()
    assert "not JSON" in said.out + said.err
