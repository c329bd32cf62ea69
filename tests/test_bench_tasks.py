"""`glance-say bench tasks --quick`: every interaction method plays a quick S3, S4 (both suite
variants) and S4-grid task end to end in the MuJoCo twin, judged from the physics, and the
HTML report holds every table."""

from __future__ import annotations

import html.parser
import json
from pathlib import Path

import pytest
from rich.console import Console

from glance_say_bt.bench import tasks as bench_tasks
from glance_say_bt.harness.html_report import write_html_report
from glance_say_bt.trees.frontends import make_frontend

pytestmark = pytest.mark.slow


class _Tables(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.captions: list[str] = []
        self.external: list[str] = []
        self._in_caption = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self._in_caption = tag == "caption"
        for name, value in attrs:
            if name in ("src", "href") and value and not value.startswith(("data:", "#")):
                self.external.append(value)
        if tag == "script":
            self.external.append("<script>")

    def handle_data(self, data: str) -> None:
        if self._in_caption:
            self.captions.append(data)

    def handle_endtag(self, tag: str) -> None:
        if tag == "caption":
            self._in_caption = False


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("bench_tasks")
    result = bench_tasks.run(quick=True, out_dir=out, console=Console(width=160), jobs=2)
    return result, out


def test_every_method_runs_a_quick_s3_s4_episode_judged_from_the_physics(quick_run) -> None:
    result, out = quick_run
    runs = result["runs"]
    assert not result["errors"], result["errors"]
    for method in bench_tasks.MAIN_METHODS:
        for suite, variant in ((s, v) for s in bench_tasks.MAIN_SUITES
                               for v in bench_tasks.VARIANTS):
            mine = [r for r in runs if r["method"] == method and r["suite"] == suite
                    and r["variant"] == variant]
            assert mine, (method, suite, variant)
            for run in mine:
                assert run["steps"], run
                # every step carries the judge's reading of the physics, in words
                for step in run["steps"]:
                    assert step["why"], step
                    if step["ok"]:
                        assert ": yes" in step["why"] and step["outcome"] == "done", step
                assert run["success"] == all(s["ok"] for s in run["steps"])
    for method in bench_tasks.MODALITY_METHODS:
        assert any(r["method"] == method and r["suite"] == "s4_grid" for r in runs), method
    ours = [r for r in runs if r["method"] == "ours" and r["shared_control"] is None]
    assert ours and all(r["success"] for r in ours), [s["why"] for r in ours for s in r["steps"]]
    saved = json.loads((out / "tasks.json").read_text())
    # a completeness and a paired table per suite variant, the modality and shared-control
    assert set(saved["tables"]) == set(result["tables"]) and len(saved["tables"]) == 6
    assert saved["model_latency_s"] == 1.5
    assert saved["confirm"] == "paper" and saved["suite_variants"] == ["gaze", "named"]
    for suffix in ("", " (gaze-dependent suites)"):
        title = f"Paired with ours: the same task, seed and step{suffix}"
        pairs = saved["tables"][title]["rows"]
        assert {(r[0], r[1]) for r in pairs} == {(make_frontend(m).label, s.upper())
                                                for m in bench_tasks.MAIN_METHODS if m != "ours"
                                                for s in bench_tasks.MAIN_SUITES}
    assert (out / "tasks.png").stat().st_size > 10_000


def test_the_html_report_is_standalone_and_holds_every_table(quick_run) -> None:
    result, out = quick_run
    page = write_html_report(out)
    text = page.read_text()
    parser = _Tables()
    parser.feed(text)
    assert not parser.external, parser.external
    for title, table in result["tables"].items():
        assert title in parser.captions
        for row in table["rows"]:
            assert row[0].strip() in text
