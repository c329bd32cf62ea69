"""The held-out language set (issue 23 part 5): the packaged file parses and uses only known
labels, the loader names what is wrong, and the scoring is right on hand-made cases. No test
here asserts an accuracy of the real matcher: the set is never tuned on."""

from __future__ import annotations

import fnmatch
import json
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from rich.console import Console

from glance_say_bt.bench import language as L
from glance_say_bt.bench import language_heldout as H
from glance_say_bt.bench.language_data import LanguageDataError, load_scene

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scene() -> Any:
    return load_scene(H.heldout_scene_path(H.HELDOUT_DATA))


@pytest.fixture(scope="module")
def registry() -> Any:
    return L.default_registry()


@pytest.fixture(scope="module")
def records(scene: Any, registry: Any) -> list[H.HeldOutRecord]:
    return H.load_heldout(H.HELDOUT_DATA, scene, registry)


# --------------------------------------------------------------------------- the file
def test_packaged_set_parses_with_known_labels_only(records: list[H.HeldOutRecord],
                                                    registry: Any) -> None:
    header = H.load_header(H.HELDOUT_DATA)
    assert header["never_tuned"] is True and set(header["fields"]) >= {"id", "text", "label"}
    assert len(records) >= 320
    known = set(registry.names()) | set(H.CLASSES)
    assert {r.label for r in records} <= known
    assert {r.label for r in records} >= known  # every primitive and every class is tried
    assert len({r.id for r in records}) == len(records)
    for r in records:
        assert r.tag, r.id
        if r.label == "ambiguous":
            assert len(set(r.candidates)) >= 2 and set(r.candidates) <= set(registry.names())
        if r.label == "refuse":
            assert r.intended in registry and r.why, r.id
    texts = [r.text.lower() for r in records]
    assert len(set(texts)) == len(texts), "a text occurs twice"


def test_package_data_globs_ship_the_set_and_its_scene() -> None:
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = conf["tool"]["setuptools"]["package-data"]["glance_say_bt.bench"]
    for path in (H.HELDOUT_DATA, H.heldout_scene_path(H.HELDOUT_DATA)):
        rel = path.relative_to(ROOT / "glance_say_bt" / "bench").as_posix()
        assert path.is_file() and any(fnmatch.fnmatch(rel, g) for g in globs), rel


def _write(tmp_path: Path, rows: list[dict[str, Any]], header: dict[str, Any] | None = None
           ) -> Path:
    head = header if header is not None else {
        "schema": "test", "never_tuned": True, "scene": H.heldout_scene_path(
            H.HELDOUT_DATA).name}
    path = tmp_path / "set.jsonl"
    path.write_text("\n".join(json.dumps(x) for x in [head, *rows]) + "\n")
    # the scene named in the header lies beside the data file
    scene_src = H.heldout_scene_path(H.HELDOUT_DATA)
    (tmp_path / scene_src.name).write_text(scene_src.read_text())
    return path


@pytest.mark.parametrize(("row", "field", "value"), [
    ({"id": "a-1", "text": "tickle the cup", "label": "tickle", "tag": "t"}, "label", "tickle"),
    ({"id": "a-1", "text": "pour the cup", "label": "pour", "tag": "t", "args": {"z": "cup"}},
     "args", "'z'"),
    ({"id": "a-1", "text": "pour the cup", "label": "pour", "tag": "t",
      "args": {"x": "teapot"}}, "args.x", "teapot"),
    ({"id": "a-1", "text": "cup to bowl", "label": "ambiguous", "tag": "t"}, "candidates", ""),
    ({"id": "a-1", "text": "pour the cup on the table", "label": "refuse", "tag": "t"},
     "intended", ""),
    ({"id": "a-1", "text": "pick this", "label": "pick", "tag": "t",
      "glances": [["that", "cup"]]}, "glances", "that"),
    ({"id": "a-1", "text": "yes", "label": "yes", "tag": "t", "colour": "red"}, "colour", ""),
    ({"id": "a-1", "text": "yes", "label": "yes"}, "tag", "missing"),
])
def test_loader_names_the_bad_field_and_value(tmp_path: Path, scene: Any, registry: Any,
                                              row: dict[str, Any], field: str,
                                              value: str) -> None:
    path = _write(tmp_path, [row])
    with pytest.raises(LanguageDataError) as err:
        H.load_heldout(path, scene, registry)
    msg = str(err.value)
    assert f"{path}:2" in msg and f"{field}:" in msg and value in msg


def test_loader_refuses_duplicate_ids_and_a_tunable_header(tmp_path: Path, scene: Any,
                                                          registry: Any) -> None:
    row = {"id": "a-1", "text": "yes", "label": "yes", "tag": "t"}
    with pytest.raises(LanguageDataError, match="already used on line 2"):
        H.load_heldout(_write(tmp_path, [row, {**row, "text": "yeah"}]), scene, registry)
    bad = {"schema": "x", "never_tuned": False, "scene": "s.json"}
    with pytest.raises(LanguageDataError, match="never_tuned"):
        H.load_heldout(_write(tmp_path, [row], bad), scene, registry)


# --------------------------------------------------------------------------- outcomes
@pytest.mark.parametrize(("result", "outcome", "acts"), [
    (SimpleNamespace(kind="command", primitive="pour", ambiguous=False), "pour", True),
    (SimpleNamespace(kind="command", primitive="pour", ambiguous=False, question="Into?"),
     "pour", False),
    (SimpleNamespace(kind="command", primitive=None, ambiguous=True, question="?"),
     "ambiguous", False),
    (SimpleNamespace(kind="command", primitive="pour", ambiguous=False, refused=True),
     "refuse", False),
    (SimpleNamespace(kind="refuse", primitive="pour"), "refuse", False),
    (SimpleNamespace(kind="cancel", primitive=None), "negation", False),
    (SimpleNamespace(kind="no", primitive=None), "no", False),
    (SimpleNamespace(kind="no", primitive=None, cancel=True), "negation", False),
    (SimpleNamespace(kind="no", primitive=None, negated="pour"), "negation", False),
    (SimpleNamespace(kind="command", primitive="pour", ambiguous=False, question="Into?",
                     refused="I can't pour into the table"), "refuse", False),
    (SimpleNamespace(kind="unknown", primitive=None, question="What?"), "unknown", False),
])
def test_outcome_of_a_parse(result: Any, outcome: str, acts: bool) -> None:
    assert H.outcome_of(result) == (outcome, acts)


def _r(rid: str, label: str, **kw: Any) -> H.HeldOutRecord:
    return H.HeldOutRecord(rid, f"words {rid}", label, kw.pop("tag", "t"), **kw)


def _p(rid: str, outcome: str, acts: bool = True, **args: str) -> H.HeldOutParse:
    return H.HeldOutParse(rid, outcome, acts, args)


def test_score_on_a_hand_case() -> None:
    recs = [_r("a", "pour"), _r("b", "put"), _r("c", "ambiguous", candidates=("put", "pour")),
            _r("d", "pick", tag="polite"), _r("e", "ambiguous", candidates=("push", "move")),
            _r("f", "refuse", intended="pour"), _r("g", "refuse", intended="pour"),
            _r("h", "negation"), _r("i", "no"), _r("j", "yes"), _r("k", "stop"),
            _r("l", "swap", args={"a": "cup", "b": "mug"}),
            _r("m", "put", accept=("move",), args={"x": "lid", "y": "box"})]
    parses = [_p("a", "put"), _p("b", "pour"), _p("c", "ambiguous", False),
              _p("d", "ambiguous", False), _p("e", "move"), _p("f", "pour"),
              _p("g", "pour", False), _p("h", "no", False), _p("i", "negation", False),
              _p("j", "unknown", False), _p("k", "stop", False),
              _p("l", "swap", a="mug", b="cup"), _p("m", "move", x="lid", place="box")]
    s = H.score_heldout(recs, parses)
    assert s["primitive_accuracy"] == {"correct": 2, "n": 5, "accuracy": 0.4}  # l and m
    assert s["put_pour_confusions"] == {"count": 2, "put_as_pour": ["b"],
                                        "pour_as_put": ["a"]}
    assert s["ambiguity"] == {"tp": 1, "fp": 1, "fn": 1, "precision": 0.5, "recall": 0.5}
    assert s["answers"] == {"correct": 3, "n": 4, "accuracy": 0.75}
    assert s["refusals"]["correct"] == 1 and s["refusals"]["acted_on"] == ["f"]
    assert s["refusals"]["refusal_stated"] == 0
    # swap's roles count in either order; m's args are checked only where the record has them
    assert s["argument_accuracy"] == {"correct": 1, "n": 2, "accuracy": 0.5}
    conf = s["confusion"]
    row, col = conf["labels"].index, conf["columns"].index
    assert conf["matrix"][row("pour")][col("put")] == 1
    assert conf["matrix"][row("ambiguous")][col("ambiguous")] == 1
    assert sum(map(sum, conf["matrix"])) == len(recs)
    assert s["per_label"]["refuse"] == {"correct": 1, "n": 2, "accuracy": 0.5}
    assert s["by_tag"]["polite"] == {"correct": 0, "n": 1, "accuracy": 0.0}
    assert {m["id"] for m in s["mistakes"]} == {"a", "b", "d", "e", "f", "j"}
    with pytest.raises(ValueError, match="paired"):
        H.score_heldout(recs, parses[::-1])


def test_evaluate_replays_the_glances(scene: Any) -> None:
    seen: list[Any] = []

    def parse(utt: Any, sc: Any, intent: Any) -> Any:
        seen.append([intent.at(w.start_s).best for w in utt.words])
        return SimpleNamespace(kind="command", primitive="put", ambiguous=False,
                               args={"x": "cup", "y": "plate"}, question=None)

    rec = _r("p", "put", glances=(("this", "cup"), ("there", "plate")))
    rec = H.HeldOutRecord("p", "put this there", "put", "deictic", glances=rec.glances)
    ticks = iter([0.0, 0.004])
    (out,) = H.evaluate_heldout([rec], scene, parse, clock=lambda: next(ticks))
    assert seen == [[None, "cup", "plate"]]
    assert out.outcome == "put" and out.acts and out.latency_ms == pytest.approx(4.0)


def test_subset_keeps_every_label(records: list[H.HeldOutRecord]) -> None:
    sub = H.subset(records, L.QUICK_HELDOUT)
    assert len(sub) <= L.QUICK_HELDOUT
    assert {r.label for r in sub} == {r.label for r in records}


# --------------------------------------------------------------------------- a run
def test_run_reports_the_heldout_set_beside_the_first(tmp_path: Path) -> None:
    def parse(utt: Any, sc: Any, intent: Any) -> Any:  # everything is a clean pour
        return SimpleNamespace(kind="command", primitive="pour", ambiguous=False, args={},
                               score=1.0, question=None)

    console = Console(width=200, record=True)
    res = L.run(quick=True, out=tmp_path, data=L.DEFAULT_DATA, speech=False, console=console,
                parser=(parse, 0.0, "stub"), heldout=H.HELDOUT_DATA)
    data = json.loads((tmp_path / "language.json").read_text())
    ho = data["heldout_set"]
    assert ho["never_tuned"] is True and ho["records_run"] <= L.QUICK_HELDOUT
    assert ho["put_pour_confusions"]["count"] == len(ho["put_pour_confusions"]["put_as_pour"])
    assert ho["put_pour_confusions"]["put_as_pour"]  # every put row came back a pour
    assert ho["ambiguity"]["tp"] == 0 and ho["refusals"]["correct"] == 0
    assert "heldout_primitive_accuracy" in data["targets_met"]
    assert (tmp_path / "language_heldout_confusion.png").stat().st_size > 0
    text = console.export_text()
    assert "Two test sets" in text and "Held-out confusion" in text
    assert res["heldout_set"]["n"] == ho["records_run"]
    # a test's own parser skips the packaged set unless it is asked for
    res = L.run(quick=True, out=None, data=L.DEFAULT_DATA, speech=False, console=console,
                parser=(parse, 0.0, "stub"))
    assert "heldout_set" not in res and res["targets_met"]["heldout_answers"] is None


def test_cli_flags() -> None:
    import argparse

    p = argparse.ArgumentParser()
    L.add_arguments(p)
    args = p.parse_args([])
    assert args.heldout == H.HELDOUT_DATA and not args.no_heldout
    args = p.parse_args(["--heldout", "x.jsonl", "--no-heldout"])
    assert args.heldout == Path("x.jsonl") and args.no_heldout


def test_a_bad_heldout_file_fails_before_any_parse(tmp_path: Path) -> None:
    calls: list[str] = []

    def parse(utt: Any, sc: Any, intent: Any) -> Any:
        calls.append(utt.text)
        return SimpleNamespace(kind="unknown", primitive=None, ambiguous=False, args={})

    bad = _write(tmp_path, [{"id": "a-1", "text": "zap it", "label": "zap", "tag": "t"}])
    with pytest.raises(LanguageDataError, match="label: 'zap'"):
        L.run(quick=True, out=None, data=L.DEFAULT_DATA, speech=False, console=Console(),
              parser=(parse, 0.0, "stub"), heldout=bad)
    assert calls == []
    import argparse

    p = argparse.ArgumentParser()
    L.add_arguments(p)
    with pytest.raises(ValueError, match=r"--heldout .*nope.jsonl: no such file"):
        L.main(p.parse_args(["--heldout", str(tmp_path / "nope.jsonl")]), Console())
