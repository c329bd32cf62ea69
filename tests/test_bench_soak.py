"""A shortened ``bench soak`` (kinematic world, 400 ticks, 50-tick windows) runs in CI:
the JSON shape, memory and latency samples in every window, and a computed verdict."""

from __future__ import annotations

import io
import json

import pytest
from rich.console import Console

from glance_say_bt.bench import soak
from glance_say_bt.cli import main


def test_a_short_soak_samples_memory_and_latency_and_computes_a_verdict(tmp_path) -> None:
    buf = io.StringIO()
    soak.run(quick=True, out_dir=tmp_path, console=Console(file=buf, width=160), ticks=400,
             world="kinematic", sample_every=50)
    result = json.loads((tmp_path / "soak.json").read_text())
    assert (tmp_path / "soak.png").is_file()
    text = buf.getvalue()
    assert text.count("Soak: 400 ticks") == 1 and "verdict:" in text
    windows = result["windows"]
    assert [w["tick"] for w in windows] == list(range(50, 401, 50))
    for w in windows:
        assert w["rss_mib"] > 0 and 0 < w["p50_ms"] <= w["p95_ms"] <= w["p99_ms"] <= w["max_ms"]
    assert windows[0]["traced_mib"] is None  # the warm-up window is untraced
    assert all(w["traced_mib"] > 0 for w in windows[1:])
    verdict = result["verdict"]
    assert verdict["rss_slope_mib_per_1000"] is not None
    assert verdict["traced_slope_mib_per_1000"] is not None
    assert isinstance(verdict["no_growth"], bool) and verdict["rule"] == soak.VERDICT_RULE
    assert result["top_growth_second_half"] and result["errors"] == []
    assert result["interactions"] >= 1 and result["faults_injected"]
    assert list(result["tables"]) and result["ticks"] == 400


def test_slope_and_rss_helpers() -> None:
    assert soak.slope_per_1000([0, 1000, 2000], [5.0, 6.0, 7.0]) == pytest.approx(1.0)
    assert soak.slope_per_1000([10], [1.0]) is None
    mib, source = soak.rss_mib()
    assert mib > 1 and source


def test_too_few_ticks_is_a_clear_error(tmp_path) -> None:
    assert main(["bench", "soak", "--ticks", "100", "--out", str(tmp_path)]) == 2


def test_the_robust_slope_ignores_a_few_transient_spikes_that_tip_least_squares() -> None:
    ticks = list(range(0, 5000, 200))
    flat = [1.5] * len(ticks)
    flat[-3] = 5.0  # a window read while a long move's trajectory was alive
    assert soak.slope_per_1000(ticks, flat) > 0.05  # least squares: "growth"
    assert abs(soak.slope_per_1000(ticks, flat, robust=True)) < 1e-9
    leak = [1.5 + 0.1 * t / 1000 for t in ticks]
    leak[3] = 5.0
    assert abs(soak.slope_per_1000(ticks, leak, robust=True) - 0.1) < 1e-6
    assert soak.slope_per_1000([1], [1.0]) is None


def test_trim_heap_says_whether_it_could_trim() -> None:
    import sys

    assert isinstance(soak.trim_heap(), bool)
    if sys.platform.startswith("linux"):
        import platform

        if platform.libc_ver()[0] == "glibc":
            assert soak.trim_heap()


def test_without_tracemalloc_the_verdict_rests_on_rss_alone() -> None:
    result = soak.measure(800, trace=False)
    assert all(w["traced_mib"] is None and not w["traced"] for w in result["windows"])
    assert result["tracemalloc"]["started_at_tick"] is None
    v = result["verdict"]
    assert v["traced_slope_mib_per_1000"] is None and v["rss_slope_mib_per_1000"] is not None
