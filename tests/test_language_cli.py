"""``glance-say parse``, ``glance-say listen`` and ``glance-say demo --voice``."""

from __future__ import annotations

import io
import json
import shutil
import struct

import pytest

from glance_say_bt.cli import main

needs_espeak = pytest.mark.skipif(
    shutil.which("espeak-ng") is None,
    reason="espeak-ng is not installed (apt-get install espeak-ng)",
)


def test_parse_prints_the_documented_record(capsys) -> None:
    assert main(["parse", "pour it into the bowl", "--look", "cup", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record == {"kind": "command", "primitive": "pour", "ambiguous": False,
                      "args": {"x": "cup", "y": "bowl"}, "score": record["score"]}
    assert 0.5 < record["score"] <= 1.5


def test_parse_stdin_gives_one_json_line_per_utterance(capsys, monkeypatch) -> None:
    lines = "stop\nyes please\nput or pour the cup\n\nsing me a song\npick up the banana\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(lines))
    assert main(["parse", "--json", "-", "--look", "cup"]) == 0
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["kind"] for r in out] == ["stop", "yes", "command", "unknown", "unknown", "command"]
    assert out[2]["ambiguous"] and set(out[2]["candidates"]) == {"put", "pour"}
    assert "banana" in out[5]["question"]
    assert all(r["text"] == t for r, t in zip(out, lines.splitlines(), strict=True))


def test_parse_refuses_an_unknown_look_target(capsys) -> None:
    assert main(["parse", "pick it up", "--look", "unicorn"]) == 2
    assert "unicorn" in capsys.readouterr().out


def _wav(path, n_samples: int, rate: int = 16000, channels: int = 1, truncate: int = 0):
    data = b"\x00\x00" * n_samples * channels
    header = b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVEfmt " + struct.pack(
        "<IHHIIHH", 16, 1, channels, rate, rate * 2 * channels, 2 * channels, 16
    ) + b"data" + struct.pack("<I", len(data))
    path.write_bytes((header + data)[: len(header + data) - truncate])
    return path


def test_listen_explains_bad_and_silent_audio(tmp_path, capsys) -> None:
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    assert main(["listen", str(empty)]) == 2
    assert "empty" in capsys.readouterr().out
    text = tmp_path / "notes.wav"
    text.write_text("not audio at all")
    assert main(["listen", str(text)]) == 2
    silent = _wav(tmp_path / "silent.wav", 16000)
    assert main(["listen", str(silent), "--json"]) == 0
    record = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert record["text"] == "" and record["parse"] is None and "silence" in record["message"]


@needs_espeak
def test_listen_hears_a_spoken_command_with_word_times(tmp_path, capsys) -> None:
    import subprocess

    wav = tmp_path / "cmd.wav"  # espeak-ng writes 22.05 kHz: listen resamples it
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(wav),
                    "pour the cup into the bowl"], check=True)
    assert main(["listen", str(wav), "--json"]) == 0
    record = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert record["text"] == "pour the cup into the bowl", record
    starts = [w[1] for w in record["words"]]
    assert starts == sorted(starts) and len(starts) == 6
    assert record["parse"]["primitive"] == "pour"
    assert record["parse"]["args"] == {"x": "cup", "y": "bowl"}


@pytest.mark.slow
@needs_espeak
def test_demo_with_voice_runs_the_audio_path(tmp_path, capsys) -> None:
    code = main(["demo", "--world", "kinematic", "--fast", "--voice", "--no-frames",
                 "--out", str(tmp_path), "--log", str(tmp_path / "run.jsonl")])
    assert code == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert [line["said"] for line in report["speech"]] == ["pour the cup into the bowl", "yes"]
    assert report["speech"][0]["heard"] == "pour the cup into the bowl"
    assert report["speech"][0]["words"], "no word times came back from the recogniser"
