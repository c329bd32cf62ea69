"""The language bench's output: its targets and whether a run met them, the tables it
prints and the figures it writes.

Why its own module: presentation only — it reads a finished result (plain data, as in
``language.json``) and never runs a parse.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from glance_say_bt.harness.results import ResultTable, save_figure

#: The issue's targets. The paper (arXiv 2603.06121) reports no numeric language figures:
#: its column prints "—".
TARGETS: dict[str, float] = {
    "primitive_accuracy": 0.95, "put_pour_confusions": 0, "ambiguous_recall": 0.9,
    "latency_p95_ms": 15.0, "pocketsphinx_rtf": 0.1,
    # issue 23: the sentence model (weights + phrasings) loads in 1.5 s on 2 cores, and
    # `glance-say parse "pour the cup into the bowl"` returns in 2.5 s from a cold start
    "model_load_s": 1.5, "cold_parse_s": 2.5,
    # issue 23 "done when", on commands written apart from the project (the held-out set):
    # >= 92 % of unambiguous commands right, no put/pour confusion, >= 95 % of the
    # yes/no/stop/negations right, the ambiguous ones still asked about
    "heldout_primitive_accuracy": 0.92, "heldout_put_pour_confusions": 0,
    "heldout_answers": 0.95, "heldout_ambiguous_recall": 0.9,
}

def targets_met(result: Mapping[str, Any]) -> dict[str, bool | None]:
    acc = result["primitive_accuracy"]["overall"]["accuracy"]
    recall = result["ambiguity"]["recall"]
    p95 = result["latency_ms"]["p95"]
    ps = result.get("speech", {}).get("recognizers", {}).get("pocketsphinx", {})
    rtf = ps.get("rtf") if ps.get("available") else None
    return {
        "primitive_accuracy": None if acc is None else acc >= TARGETS["primitive_accuracy"],
        "put_pour_confusions": result["put_pour_confusions"]["count"]
        <= TARGETS["put_pour_confusions"],
        "ambiguous_recall": None if recall is None else recall >= TARGETS["ambiguous_recall"],
        "latency_p95_ms": None if p95 is None else p95 <= TARGETS["latency_p95_ms"],
        "pocketsphinx_rtf": None if rtf is None else rtf <= TARGETS["pocketsphinx_rtf"],
        **_startup_met(result),
        **_heldout_met(result),
    }


def _heldout_met(result: Mapping[str, Any]) -> dict[str, bool | None]:
    ho = result.get("heldout_set")
    if not ho:
        return {k: None for k in ("heldout_primitive_accuracy", "heldout_put_pour_confusions",
                                  "heldout_answers", "heldout_ambiguous_recall")}
    acc, ans = ho["primitive_accuracy"]["accuracy"], ho["answers"]["accuracy"]
    recall = ho["ambiguity"]["recall"]
    return {
        "heldout_primitive_accuracy":
            None if acc is None else acc >= TARGETS["heldout_primitive_accuracy"],
        "heldout_put_pour_confusions":
            ho["put_pour_confusions"]["count"] <= TARGETS["heldout_put_pour_confusions"],
        "heldout_answers": None if ans is None else ans >= TARGETS["heldout_answers"],
        "heldout_ambiguous_recall":
            None if recall is None else recall >= TARGETS["heldout_ambiguous_recall"],
    }


def _startup_met(result: Mapping[str, Any]) -> dict[str, bool | None]:
    started = result.get("startup") or {}
    cold = started.get("cold_parse_s")
    load = result.get("model_load_s") if started else None
    return {
        "model_load_s": None if load is None else load <= TARGETS["model_load_s"],
        "cold_parse_s": None if cold is None else cold <= TARGETS["cold_parse_s"],
    }


def _f(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _acc(c: Mapping[str, Any]) -> str:
    return f"{_f(c['accuracy'])} ({c['correct']}/{c['n']})"


ABBREV = {"ambiguous": "amb", "unknown": "unk", "rotate": "rot", "grasp": "grsp"}


def tables(result: Mapping[str, Any]) -> list[ResultTable]:
    """The text-part figures beside the targets, the confusion matrix, the speech figures."""
    t = ResultTable(
        title=f"Command understanding ({result['matcher']}, {result['records_run']} text "
        "utterances, gaze replayed at synthetic word times)",
        columns=["figure", "ours", "paper", "target"],
        caption="paper = Glance-Say (arXiv 2603.06121): no numeric language figures, — ; "
        "unambiguous = kind command, primitive known (incl. those that must ask for a slot)",
    )
    pa = result["primitive_accuracy"]
    t.add("primitive accuracy, unambiguous commands", _acc(pa["overall"]), "—",
          f">= {TARGETS['primitive_accuracy']:.2f}")
    for name, c in pa["per_primitive"].items():
        if c["n"]:
            t.add(f"  {name}", _acc(c), "—", "")
    t.add("  those that need no question", _acc(pa["clean"]), "—", "")
    if "unseen_frames" in pa:
        t.add("  those whose frame is no registry phrase", _acc(pa["unseen_frames"]), "—", "")
    held = result.get("held_out")
    if held:
        t.add("  held-out half (even ids, never tuned on)", _acc(held["primitive_accuracy"]),
              "—", "")
    pp = result["put_pour_confusions"]
    t.add("put ↔ pour confusions (put as pour / pour as put)",
          f"{pp['count']} ({len(pp['put_as_pour'])} / {len(pp['pour_as_put'])})", "—",
          f"{TARGETS['put_pour_confusions']:g}")
    t.add("kind accuracy (command / yes / no / stop / unknown)", _acc(result["kind_accuracy"]),
          "—", "")
    amb = result["ambiguity"]
    t.add("ambiguity flag precision", _f(amb["precision"]), "—", "")
    t.add(f"ambiguity flag recall ({amb['tp']}/{amb['tp'] + amb['fn']})", _f(amb["recall"]),
          "—", f">= {TARGETS['ambiguous_recall']:.2f}")
    asks = result["asks"]
    t.add("asks a question: precision / recall",
          f"{_f(asks['precision'])} / {_f(asks['recall'])}", "—", "")
    t.add("argument accuracy (every expected object right)",
          _acc(result["argument_accuracy"]), "—", "")
    lat = result["latency_ms"]
    t.add("latency per utterance, median / p95 / max (ms)",
          f"{_f(lat['median'], 2)} / {_f(lat['p95'], 2)} / {_f(lat['max'], 2)}", "—",
          f"<= {TARGETS['latency_p95_ms']:g} (p95)")
    started = result.get("startup")
    if started:
        t.add(f"model load (s): {started['backend']} weights {started['weights_load_s']:.2f}"
              f" + phrasings {started['phrases_s']:.2f} (disk cache {started['phrase_cache']})",
              _f(result["model_load_s"], 2), "—", f"<= {TARGETS['model_load_s']:g}")
        cold = started["cold_parse_s"]
        t.add(f"cold start: glance-say parse {started['cold_parse_text']!r} (s, wall)",
              _f(cold, 2) if cold is not None else f"n/a ({started['cold_parse_error']})",
              "—", f"<= {TARGETS['cold_parse_s']:g}")
    else:
        t.add("model load (s)", _f(result["model_load_s"], 2), "—", "")
    out = [t, confusion_table(result)]
    if result.get("heldout_set"):
        out += [sets_table(result), heldout_confusion_table(result["heldout_set"])]
    sp = result.get("speech") or {}
    if sp.get("recognizers") or not sp.get("available", True):
        out.append(speech_table(sp))
    return out


def confusion_table(result: Mapping[str, Any]) -> ResultTable:
    conf = result["confusion"]
    labels = conf["labels"]
    m = np.asarray(conf["matrix"], dtype=int)
    keep = [i for i in range(len(labels)) if m[i].sum() or m[:, i].sum()]
    t = ResultTable(
        title="Confusion matrix (rows: expected, columns: parsed; put ↔ pour marked *)",
        columns=["expected", *(ABBREV.get(labels[i], labels[i]) for i in keep)],
    )
    for i in keep:
        cells = []
        for j in keep:
            v = int(m[i, j])
            star = v and {labels[i], labels[j]} == {"put", "pour"}
            cells.append(("." if v == 0 else str(v)) + ("*" if star else ""))
        t.add(labels[i], *cells)
    return t


def sets_table(result: Mapping[str, Any]) -> ResultTable:
    """The first set beside the held-out one, figure by figure."""
    ho = result["heldout_set"]
    t = ResultTable(
        title=f"Two test sets: the first ({result['records_run']} run) beside the held-out "
        f"one ({ho['records_run']} run; written apart from the phrase list, never tuned on)",
        columns=["figure", "first set", "held-out set", "target (held-out)"],
        caption="unambiguous = a primitive row; answers = yes / no / stop (held-out: and "
        "negations: a no or a cancel); refused = not acted on (no clean command)",
    )
    pa, hpa = result["primitive_accuracy"], ho["primitive_accuracy"]
    t.add("primitive accuracy, unambiguous commands", _acc(pa["overall"]), _acc(hpa),
          f">= {TARGETS['heldout_primitive_accuracy']:.2f}")
    for name, c in ho["per_label"].items():
        first = pa["per_primitive"].get(name)
        if c["n"] and first is not None:
            t.add(f"  {name}", _acc(first) if first["n"] else "—", _acc(c), "")
    pp, hpp = result["put_pour_confusions"], ho["put_pour_confusions"]
    t.add("put ↔ pour confusions (put as pour / pour as put)",
          f"{pp['count']} ({len(pp['put_as_pour'])} / {len(pp['pour_as_put'])})",
          f"{hpp['count']} ({len(hpp['put_as_pour'])} / {len(hpp['pour_as_put'])})",
          f"{TARGETS['heldout_put_pour_confusions']:g}")
    amb, hamb = result["ambiguity"], ho["ambiguity"]
    t.add("ambiguity flag precision", _f(amb["precision"]), _f(hamb["precision"]), "")
    t.add("ambiguity flag recall", f"{_f(amb['recall'])} ({amb['tp']}/{amb['tp'] + amb['fn']})",
          f"{_f(hamb['recall'])} ({hamb['tp']}/{hamb['tp'] + hamb['fn']})",
          f">= {TARGETS['heldout_ambiguous_recall']:.2f}")
    ans = result.get("answers")
    t.add("answers: yes / no / stop (/ negation)", _acc(ans) if ans else "—",
          _acc(ho["answers"]), f">= {TARGETS['heldout_answers']:.2f}")
    for name in ("yes", "no", "stop", "negation"):
        c = ho["per_label"].get(name)
        if c and c["n"]:
            t.add(f"  {name}", "", _acc(c), "")
    ref = ho["refusals"]
    t.add(f"impossible targets refused (stated as a refusal: {ref['refusal_stated']})", "—",
          _acc(ref), "")
    t.add("argument accuracy (right primitive, every object right)",
          _acc(result["argument_accuracy"]), _acc(ho["argument_accuracy"]), "")
    return t


def heldout_confusion_table(ho: Mapping[str, Any]) -> ResultTable:
    """Rows: the held-out label; columns: the parse's outcome (only those that occur)."""
    conf = ho["confusion"]
    rows, cols = conf["labels"], conf["columns"]
    m = np.asarray(conf["matrix"], dtype=int)
    keep_r = [i for i in range(len(rows)) if m[i].sum()]
    keep_c = [j for j in range(len(cols)) if m[:, j].sum()]
    t = ResultTable(
        title="Held-out confusion (rows: expected label, columns: parsed outcome; put ↔ pour "
        "marked *)",
        columns=["expected", *(ABBREV.get(cols[j], cols[j]) for j in keep_c), "right"],
    )
    for i in keep_r:
        cells = []
        for j in keep_c:
            v = int(m[i, j])
            star = v and {rows[i], cols[j]} == {"put", "pour"}
            cells.append(("." if v == 0 else str(v)) + ("*" if star else ""))
        t.add(rows[i], *cells, _acc(ho["per_label"][rows[i]]))
    return t


def heldout_mistakes(result: Mapping[str, Any], console: Console, limit: int = 40) -> None:
    """Each held-out record parsed wrong: the words, the label, the outcome."""
    ho = result.get("heldout_set")
    if not ho:
        return
    wrong = ho["mistakes"]
    console.print(f"{len(wrong)} held-out utterances parsed wrong (first "
                  f"{min(limit, len(wrong))}; all in the JSON):", markup=False)
    for m in wrong[:limit]:
        console.print(f"  {m['id']} {m['text']!r}: expected {m['label']}, got {m['got']}"
                      f"{' (acted)' if m['acts'] else ''} q={m['question']!r}",
                      markup=False, highlight=False)


def speech_table(sp: Mapping[str, Any]) -> ResultTable:
    voices = ", ".join(f"{v['name']} {v['speed_wpm']}" for v in sp.get("voices", []))
    t = ResultTable(
        title=f"Speech: espeak-ng renderings of the speech subset ({sp.get('utterances', 0)} "
        f"utterances x voices {voices or '—'})",
        columns=["recogniser", "renderings", "WER", "RTF", "decode median (ms)",
                 "primitive acc.", "kind acc.", "load (s)"],
        caption=f"RTF = decode time / audio duration; target pocketsphinx RTF <= "
        f"{TARGETS['pocketsphinx_rtf']:g}; paper: —",
    )
    if not sp.get("available", False):
        t.add("—", sp.get("reason", "not run"), "", "", "", "", "", "")
        return t
    for name, r in sp["recognizers"].items():
        if not r.get("available"):
            t.add(name, r.get("reason") or "not installed", "", "", "", "", "", "")
            continue
        t.add(name, r["renderings"], _f(r["wer"]), _f(r["rtf"]),
              _f(r["decode_ms"]["median"], 0), _acc(r["primitive_accuracy"]),
              _acc(r["kind_accuracy"]), _f(r["load_s"], 2))
        for voice, w in r["wer_by_voice"].items():
            t.add(f"  {voice}", "", _f(w), "", "", "", "", "")
    return t


def print_mistakes(result: Mapping[str, Any], console: Console, limit: int = 60) -> None:
    """Each wrong parse: the words, what was expected, what came back."""
    mistakes = result["mistakes"]
    if not mistakes:
        console.print("no mistakes on the text set")
        return
    console.print(f"{len(mistakes)} text utterances with a wrong field "
                  f"(first {min(limit, len(mistakes))}; all in the JSON):", markup=False)
    for m in mistakes[:limit]:
        e, g = m["expected"], m["got"]
        console.print(
            f"  {m['id']} {m['text']!r} [{','.join(m['wrong'])}]: expected {e['kind']}/"
            f"{e['primitive']} amb={e['ambiguous']} asks={e['asks']} args={dict(e['args'])}; "
            f"got {g['kind']}/{g['primitive']} amb={g['ambiguous']} asks={g['asks']} "
            f"args={dict(g['args'])} q={g['question']!r}",
            markup=False, highlight=False,
        )


def plot(result: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """The confusion matrix as a heatmap and the latency histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conf = result["confusion"]
    fig, ax = plt.subplots(figsize=(8.0, 6.8))
    im = _confusion_heatmap(ax, conf["matrix"], conf["labels"], conf["labels"], "Blues")
    ax.set_xlabel("parsed")
    ax.set_ylabel("expected")
    pp = result["put_pour_confusions"]["count"]
    ax.set_title(f"Command understanding: confusion matrix ({result['records_run']} "
                 f"utterances; put ↔ pour confusions: {pp}, in red)", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046, label="share of the row")
    paths = [save_figure(fig, out_dir / "language_confusion.png")]
    lat = [p["latency_ms"] for p in result["predictions"] if math.isfinite(p["latency_ms"])]
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    if lat:
        lo = max(min(lat), 1e-3)
        hi = max(max(lat), TARGETS["latency_p95_ms"]) * 1.2
        bins = np.geomspace(lo, hi, 40)  # log: the yes/no/stop fast path is µs, a parse ms
        ax.hist(np.clip(lat, lo, None), bins=bins, color="tab:blue", alpha=0.8)
        ax.set_xscale("log")
        stats = result["latency_ms"]
        ax.axvline(stats["median"], color="k", ls="--", lw=1, label=f"median "
                   f"{stats['median']:.2f} ms")
        ax.axvline(stats["p95"], color="tab:orange", ls="--", lw=1,
                   label=f"p95 {stats['p95']:.2f} ms")
    ax.axvline(TARGETS["latency_p95_ms"], color="tab:red", lw=1.5,
               label=f"target {TARGETS['latency_p95_ms']:g} ms")
    ax.set_xlabel("parse latency per text utterance (ms, after load; log scale)")
    ax.set_ylabel("utterances")
    ax.legend(fontsize=8)
    ax.set_title("Command understanding latency", fontsize=9)
    paths.append(save_figure(fig, out_dir / "language_latency.png"))
    if result.get("heldout_set"):
        paths.append(_plot_heldout(result["heldout_set"], out_dir))
    return paths


def _confusion_heatmap(ax: Any, matrix: Any, rows: Sequence[str], cols: Sequence[str],
                       cmap: str) -> Any:
    """A confusion matrix drawn on ``ax``, each row as shares of itself, every non-zero cell
    counted and put ↔ pour in red; returns the image for a colour bar."""
    m = np.asarray(matrix, dtype=float)
    norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1.0)
    im = ax.imshow(norm, cmap=cmap, vmin=0.0, vmax=1.0)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if m[i, j]:
                pp = {rows[i], cols[j]} == {"put", "pour"}
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center", fontsize=8,
                        color="red" if pp else ("white" if norm[i, j] > 0.5 else "black"),
                        fontweight="bold" if pp else "normal")
    ax.set_xticks(range(len(cols)), cols, rotation=45, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    return im


def _plot_heldout(ho: Mapping[str, Any], out_dir: Path) -> Path:
    """The held-out confusion table as a heatmap (rows: label, columns: outcome)."""
    import matplotlib.pyplot as plt

    conf = ho["confusion"]
    fig, ax = plt.subplots(figsize=(9.0, 7.0))
    im = _confusion_heatmap(ax, conf["matrix"], conf["labels"], conf["columns"], "Greens")
    ax.set_xlabel("parsed outcome")
    ax.set_ylabel("expected label")
    acc = ho["primitive_accuracy"]["accuracy"]
    ax.set_title(f"Held-out set (never tuned on, {ho['records_run']} utterances): primitive "
                 f"accuracy {_f(acc)}, answers {_f(ho['answers']['accuracy'])}, put ↔ pour "
                 f"{ho['put_pour_confusions']['count']}", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046, label="share of the row")
    return save_figure(fig, out_dir / "language_heldout_confusion.png")
