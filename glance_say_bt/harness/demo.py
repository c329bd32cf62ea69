"""``glance-say demo``: a whole Glance-Say interaction, performed by the simulated Panda.

The console shows the part of the tree that ticked (with statuses and feedback), the scene
graph's relations and the conversation. On the MuJoCo twin (``world="sim"``, the demo's
default) frames from the wrist camera and the user's ego camera are rendered every few
ticks into ``OUT/frames/`` and ``OUT/demo.gif``. At the end a report says whether the world
ended as the command asked (judged from the physics-synced scene graph), how long the
command and the task took, and where the run log, frames, plot (``OUT/demo.png``: the TCP
path and its distance to the target over time) and ``OUT/report.json`` are.

Frames are rendered from a copy of the physics state (``MjData``), so rendering or not never
changes how a run ends.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
import py_trees
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.text import Text

from glance_say_bt.harness import scenarios
from glance_say_bt.harness.results import ResultTable, save_figure

if TYPE_CHECKING:
    import mujoco

    from glance_say_bt.dialogue import io as dialogue_io
    from glance_say_bt.registry import PrimitiveRegistry

DEFAULT_OUT_DIR = Path("results") / "demo"
FRAME_EVERY_TICKS = 5  # 4 frames per simulated second at 20 Hz
GIF_SPEED = 2.0  # the GIF plays at this many times real time
CAMERAS = ("both", "robot", "ego")
_WRIST_PX = (320, 240)  # width, height of a rendered wrist frame
#: the ego camera's pinhole spans 110°, where the objects are small: its centre is cropped
#: (half the width: ~70° across) and scaled to the frame height
_EGO_RENDER_PX = (400, 400)
_EGO_CROP = 0.5


@dataclass
class DemoResult:
    """How a demo run ended, and what it wrote; true when it succeeded."""

    ok: bool
    why: str
    scenario: str
    world: str
    outcome: str | None
    sim_s: float
    wall_s: float
    files: dict[str, Path] = field(default_factory=dict)
    frames: int = 0
    rendering: str | None = None  # why no frames were rendered, when none were

    def __bool__(self) -> bool:
        return self.ok


def _relations(sr: scenarios.ScenarioRun) -> Text:
    scene = sr.scene
    lines = []
    for obj in scene.objects():
        rel = scene.relation_of(obj.id)
        what = "floating" if rel is None else f"{rel[0]} {rel[1]}"
        lines.append(f"{obj.id:<10} {what}")
    return Text("\n".join(lines))


def dialogue_lines(
    said: Sequence[tuple[float, str]], heard: Sequence[dialogue_io.Utterance], last: int = 4
) -> list[str]:
    """The dialogue panel's lines: the ``last`` lines of each side, in the order they were
    spoken (a line heard on the tick the robot spoke comes first: the tree heard it
    before it answered)."""
    lines = [(u.t_s, 0, f"user : {u.text}") for u in heard[-last:]]
    lines += [(t_s, 1, f"robot: {text}") for t_s, text in said[-last:]]
    return [text for _, _, text in sorted(lines, key=lambda line: line[:2])]


def _view(sr: scenarios.ScenarioRun, wall_s: float | None = None) -> Group:
    session = sr.session
    root = session.tree.root
    tree_text = py_trees.display.unicode_tree(
        root,
        show_status=True,
        visited=session.tree.snapshot_visitor.visited,
        previously_visited=session.tree.snapshot_visitor.previously_visited,
        show_only_visited=True,
    )
    header = Text.from_markup(
        f"[bold]{sr.scenario.name}[/] ({sr.world})  t = {session.clock.now_s():6.2f} s   "
        f"tick {session.ticks}   target: [bold]{session.blackboard('/intent/target') or '—'}[/]"
    )
    lines: list[Any] = [header]
    if sr.trace:
        last = sr.trace[-1]
        tcp = ", ".join(f"{v:.3f}" for v in last.tcp_m)
        held = last.held or "nothing"
        extra = f"   wall {wall_s:5.1f} s" if wall_s is not None else ""
        lines.append(Text(f"TCP ({tcp}) m   holding {held}{extra}"))
    return Group(
        *lines,
        Panel(Text.from_ansi(tree_text), title="behaviour tree (ticked part)", expand=False),
        Panel(_relations(sr), title="scene graph", expand=False),
        Panel(Text("\n".join(dialogue_lines(sr.dialogue.said, sr.dialogue.heard)) or "…"),
              title="dialogue", expand=False),
    )


class FrameRecorder:
    """Renders the wrist (robot) and/or ego camera of a sim run every ``every`` ticks and
    writes PNG frames and a GIF. Construct it only when rendering is available."""

    def __init__(
        self, sr: scenarios.ScenarioRun, out_dir: Path, *, every: int, camera: str = "both"
    ) -> None:
        import mujoco

        from glance_say_bt.sim.cameras import EGO_CAMERA, ROBOT_CAMERA, CameraRenderer

        if sr.twin is None:
            raise ValueError("FrameRecorder: frames need the sim world")
        if every < 1:
            raise ValueError(f"FrameRecorder: every must be >= 1 tick, got {every!r}")
        if camera not in CAMERAS:
            raise ValueError(f"FrameRecorder: camera must be one of {CAMERAS}, got {camera!r}")
        self.sr = sr
        self.every = int(every)
        self.frames_dir = out_dir / "frames"
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        for old in self.frames_dir.glob("frame_*.png"):
            old.unlink()  # a previous, longer run's frames would pollute this one's
        self.gif_path = out_dir / "demo.gif"
        world = sr.twin.world
        self.model: mujoco.MjModel = world.model
        self._source: mujoco.MjData = world.data
        self._copy: mujoco.MjData = mujoco.MjData(self.model)
        self._renderers: list[tuple[Any, float]] = []  # (renderer, central crop)
        if camera in ("both", "robot"):
            self._renderers.append((CameraRenderer(self.model, ROBOT_CAMERA, *_WRIST_PX), 1.0))
        if camera in ("both", "ego"):
            ego = CameraRenderer(self.model, EGO_CAMERA, *_EGO_RENDER_PX)
            self._renderers.append((ego, _EGO_CROP))
        self.paths: list[Path] = []
        self._images: list[Any] = []
        self.render_s = 0.0

    def maybe(self, ticks: int) -> None:
        if ticks % self.every == 0:
            self.capture()

    def capture(self) -> None:
        """Render the current state into the next frame (from a copy of the physics)."""
        import mujoco
        from PIL import Image, ImageDraw

        t0 = time.perf_counter()
        src, d = self._source, self._copy
        d.qpos[:] = src.qpos
        d.mocap_pos[:] = src.mocap_pos
        d.mocap_quat[:] = src.mocap_quat
        t_s = self.sr.session.clock.now_s()
        if self.sr.head is not None and self.model.nmocap:
            self.sr.head.apply(self.model, d, t_s)
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        height = _WRIST_PX[1]
        images = [_crop(Image.fromarray(r.rgb(d)), crop, height) for r, crop in self._renderers]
        caption_px = 18
        frame = Image.new("RGB", (sum(im.width for im in images), height + caption_px))
        x = 0
        for im in images:
            frame.paste(im, (x, caption_px))
            x += im.width
        held = self.sr.scene.held()
        said = self.sr.dialogue.said[-1][1] if self.sr.dialogue.said else ""
        text = f"{self.sr.scenario.name}  t={t_s:5.1f}s" + (f"  holding {held}" if held else "")
        text += f"  {said[:60]}" if said else ""
        ImageDraw.Draw(frame).text((4, 3), text, fill=(255, 255, 255))
        path = self.frames_dir / f"frame_{len(self.paths) + 1:04d}.png"
        frame.save(path)
        self.paths.append(path)
        self._images.append(frame)
        self.render_s += time.perf_counter() - t0

    def write_gif(self, dt_s: float) -> Path | None:
        """The frames as a GIF playing at :data:`GIF_SPEED` × real time."""
        if not self._images:
            return None
        duration_ms = max(20, round(1000.0 * self.every * dt_s / GIF_SPEED))
        first, *rest = (im.quantize(colors=128) for im in self._images)
        first.save(self.gif_path, save_all=True, append_images=rest, duration=duration_ms,
                   loop=0, optimize=True)
        return self.gif_path

    def close(self) -> None:
        for r, _ in self._renderers:
            r.close()
        self._renderers = []


def _crop(image: Any, share: float, height_px: int) -> Any:
    """The central ``share`` of ``image`` (both axes), scaled to ``height_px`` tall."""
    if share < 1.0:
        w, h = image.size
        cw, ch = round(w * share), round(h * share)
        left, top = (w - cw) // 2, (h - ch) // 2
        image = image.crop((left, top, left + cw, top + ch))
    if image.height != height_px:
        width_px = round(image.width * height_px / image.height)
        image = image.resize((width_px, height_px))
    return image


def plot_trace(sr: scenarios.ScenarioRun, out_path: Path) -> Path | None:
    """Three panels: the TCP path seen from above (with the objects where they started),
    TCP height over time, and the TCP's distance to the target over time, with the command
    and the outcome marked. ``None`` when there is no trace."""
    if not sr.trace:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([s.t_s for s in sr.trace])
    tcp = np.array([s.tcp_m for s in sr.trace])
    dist = np.array([np.nan if s.distance_m is None else s.distance_m for s in sr.trace])
    fig, (ax_xy, ax_z, ax_d) = plt.subplots(1, 3, figsize=(13, 3.8))
    for obj in sr.initial_scene.objects():
        if obj.label == "bead":
            continue
        x, y = obj.pose.pos_m[0], obj.pose.pos_m[1]
        ax_xy.add_patch(plt.Rectangle((y - obj.size_m[1] / 2, x - obj.size_m[0] / 2),
                                      obj.size_m[1], obj.size_m[0], fill=False, lw=0.8,
                                      ec="tab:gray"))
        ax_xy.annotate(obj.id, (y, x), fontsize=7, ha="center", va="center", color="tab:gray")
    ax_xy.plot(tcp[:, 1], tcp[:, 0], color="tab:blue", lw=1.2, label="TCP")
    ax_xy.plot(tcp[0, 1], tcp[0, 0], "o", color="tab:green", ms=4, label="start")
    ax_xy.set_xlabel("y [m]")
    ax_xy.set_ylabel("x [m] (away from the robot)")
    ax_xy.set_aspect("equal")
    ax_xy.invert_xaxis()  # the robot's view: +y to the left
    ax_xy.set_title("TCP path, top view", fontsize=10)
    ax_z.plot(t, tcp[:, 2], color="tab:blue", lw=1.2)
    ax_z.set_xlabel("time [s]")
    ax_z.set_ylabel("TCP height [m]")
    ax_z.set_title("TCP height", fontsize=10)
    ax_d.plot(t, dist, color="tab:red", lw=1.2)
    ax_d.set_xlabel("time [s]")
    ax_d.set_ylabel(f"TCP to the {sr.scenario.target or 'target'} [m]")
    ax_d.set_title("distance to the target", fontsize=10)
    for ax in (ax_z, ax_d):
        if sr.command_s is not None:
            ax.axvline(sr.command_s, color="k", ls="--", lw=0.8, label="command heard")
        if sr.outcome_s is not None:
            ax.axvline(sr.outcome_s, color="tab:green", ls=":", lw=1.0, label="outcome")
        for t_s, text in sr.fired:
            ax.axvline(t_s, color="tab:orange", ls="-.", lw=0.8, label=f"'{text}'")
    ax_d.legend(fontsize=7)
    ax_xy.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Glance-Say demo '{sr.scenario.name}' ({sr.world} world)")
    return save_figure(fig, out_path, dpi=100)


def _start_recorder(
    sr: scenarios.ScenarioRun, out_dir: Path, every: int, camera: str
) -> tuple[FrameRecorder | None, str | None]:
    """A recorder, or why there is none (said once, and the run goes on without frames)."""
    if sr.twin is None:
        return None, "frames come from the MuJoCo cameras: the kinematic world has none"
    from glance_say_bt.sim.gl import RenderingUnavailableError, rendering_available

    ok, why = rendering_available()
    if not ok:
        return None, f"rendering is unavailable ({why})"
    try:
        return FrameRecorder(sr, out_dir, every=every, camera=camera), None
    except RenderingUnavailableError as exc:
        return None, f"rendering is unavailable ({exc})"


def _fmt_s(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f} s"


def _speech_record(sr: scenarios.ScenarioRun) -> list[dict[str, object]] | None:
    """What the user said and what the recogniser heard (``--voice``), else ``None``."""
    if sr.voiced is None:
        return None
    return [
        {"t_s": line.t_s, "said": line.said, "heard": line.heard,
         "words": [[w.text, w.start_s, w.end_s] for w in line.words],
         "duration_s": line.duration_s, "decode_s": line.decode_s}
        for line in sr.voiced.record
    ]


@dataclass(frozen=True)
class DemoConfig:
    """How :func:`run_demo` plays a scenario and what it writes (``glance-say demo``'s flags).

    A frozen value, checked when it is made, so a bad setting fails before the world is
    built; the defaults are the demo's.
    """

    world: str = "sim"
    """``"sim"`` (the MuJoCo twin) or ``"kinematic"`` (the ideal arm the tests use)."""
    seed: int = 0
    """The scripted gaze's noise and the user's head sway."""
    speed: float = 4.0
    """Playback speed when paced: simulated seconds per wall second (> 0)."""
    log_path: Path | None = None
    """The JSONL run log (``glance-say replay`` reads it); ``None`` writes none."""
    out_dir: Path | None = DEFAULT_OUT_DIR
    """Receives ``demo.png``, ``report.json`` and the frames; ``None`` writes nothing but
    the run log."""
    frames: bool = True
    """Render camera frames and a GIF into ``out_dir`` (sim only)."""
    frame_every: int = FRAME_EVERY_TICKS
    """Render every this many ticks (>= 1)."""
    camera: str = "both"
    """Which view the frames show: ``both``, ``robot`` (wrist) or ``ego``."""
    voice: bool = False
    """The user's lines go through espeak-ng audio and the offline recogniser."""
    perception: str | None = None
    intent: str | None = None  # the tree's intent estimator (--intent); None: the paper's
    """``"perceived"`` (the default in the sim world when it can render: the robot looks
    around first, the ego view comes from rendered frames, the views are aligned) or
    ``"given"`` (ellipses projected from the physics state; the kinematic world's only
    mode)."""
    registry: PrimitiveRegistry | None = field(default=None, compare=False)
    """The primitives the tree understands (``None``: the built-ins; ``demo --plugin``
    adds a designer's)."""

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed!r}")
        if self.camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {self.camera!r}")
        if self.frame_every < 1:
            raise ValueError(f"frame_every must be >= 1 tick, got {self.frame_every!r}")


def run_demo(
    scenario: str = "pour",
    config: DemoConfig | None = None,
    *,
    console: Console | None = None,
    pace: Callable[[float], None] | None = None,
) -> DemoResult:
    """Play ``scenario`` as ``config`` says (default :class:`DemoConfig`) and report on it.

    ``pace(seconds)`` (e.g. ``time.sleep``) holds the display to ``config.speed`` × real
    time (simulated seconds per wall second; a slow machine simply runs slower); ``None``
    runs as fast as it can. ``config.out_dir`` receives ``demo.png`` and ``report.json``,
    and with ``config.frames`` (sim only) every ``frame_every``-th tick's ``camera`` view
    in ``frames/`` plus ``demo.gif``.
    """
    cfg = config if config is not None else DemoConfig()
    console = console or Console()
    wall0 = time.perf_counter()
    rendering = cfg.out_dir is not None and cfg.frames
    perception = _perception_mode(cfg.perception, cfg.world, console)
    if perception == "perceived" and cfg.world == "sim":
        console.print("the robot looks around the workspace with its wrist camera …")
    sr = scenarios.start(scenario, world=cfg.world, seed=cfg.seed, log_path=cfg.log_path,
                         cameras=rendering, voice=cfg.voice, perception=perception,
                         intent=cfg.intent, registry=cfg.registry)
    session = sr.session
    session.tree.visitors.append(py_trees.visitors.SnapshotVisitor())
    session.tree.snapshot_visitor = session.tree.visitors[-1]
    console.rule(f"[bold]Glance-Say demo: {sr.scenario.name} ({cfg.world} world)")
    console.print(sr.scenario.description)
    recorder, no_frames = None, None
    if rendering:
        recorder, no_frames = _start_recorder(sr, cfg.out_dir, cfg.frame_every, cfg.camera)
        if no_frames:
            console.print(f"[yellow]no frames:[/] {no_frames}; going on without them")
    t_start = session.clock.now_s()
    finished = _play(sr, recorder, console, pace=pace, speed=cfg.speed, t_start=t_start,
                     wall0=wall0)
    limit = f"did not finish within {_fmt_s(sr.time_limit_s())} (outcome {session.outcome!r})"
    ok, why = sr.judge() if finished else (False, limit)
    wall_s = time.perf_counter() - wall0
    sim_s = session.clock.now_s() - t_start
    files = _output_files(sr, recorder, cfg)
    result = DemoResult(
        ok=ok,
        why=why,
        scenario=sr.scenario.name,
        world=cfg.world,
        outcome=session.outcome,
        sim_s=sim_s,
        wall_s=wall_s,
        files=files,
        frames=len(recorder.paths) if recorder is not None else 0,
        rendering=no_frames,
    )
    if cfg.out_dir is not None:
        files["report"] = _write_report(sr, result, cfg.out_dir / "report.json", recorder)
        from glance_say_bt.harness.html_report import ReportError, write_html_report

        try:
            files["HTML report"] = write_html_report(cfg.out_dir)
        except ReportError as exc:  # the run is over; a report problem must not fail it
            console.print(f"[yellow]no HTML report:[/] {exc}")
    _render_report(console, sr, result, recorder)
    return result


def _play(
    sr: scenarios.ScenarioRun,
    recorder: FrameRecorder | None,
    console: Console,
    *,
    pace: Callable[[float], None] | None,
    speed: float,
    t_start: float,
    wall0: float,
) -> bool:
    """Tick the session (live view, frames, pacing) until the scenario finishes or its time
    limit passes; true when it finished. Closes the session and the recorder."""
    session = sr.session
    max_ticks = int(sr.time_limit_s() * session.rate_hz)
    loop0 = time.perf_counter()
    finished = False
    try:
        with Live(console=console, refresh_per_second=10, transient=False) as live:
            if recorder is not None:
                recorder.capture()
            for _ in range(max_ticks):
                session.tick()
                if recorder is not None:
                    recorder.maybe(session.ticks)
                if session.ticks % 2 == 0:
                    live.update(_view(sr, time.perf_counter() - wall0))
                if pace is not None:
                    ahead = (session.clock.now_s() - t_start) / speed - (
                        time.perf_counter() - loop0
                    )
                    if ahead > 0:
                        pace(ahead)
                if sr.finished():
                    finished = True
                    break
            live.update(_view(sr, time.perf_counter() - wall0))
    finally:
        session.close()
        if recorder is not None:
            recorder.close()
    return finished


def _output_files(
    sr: scenarios.ScenarioRun, recorder: FrameRecorder | None, cfg: DemoConfig
) -> dict[str, Path]:
    """Write the GIF and the plot; the run's files by what they are (the report's list)."""
    files: dict[str, Path] = {}
    if cfg.log_path is not None:
        files["run log"] = Path(cfg.log_path)
    if recorder is not None and recorder.paths:
        files["frames folder"] = recorder.frames_dir
        gif = recorder.write_gif(sr.session.dt_s)
        if gif is not None:
            files["GIF"] = gif
    if cfg.out_dir is not None:
        png = plot_trace(sr, cfg.out_dir / "demo.png")
        if png is not None:
            files["plot"] = png
    return files


def _perception_mode(perception: str | None, world: str, console: Console) -> str:
    mode, why = scenarios.resolve_perception(perception, world)
    if why is not None:
        console.print(f"[yellow]perception off:[/] {why}; the ego view is projected from the "
                      "physics state instead")
    return mode


def _perception_record(sr: scenarios.ScenarioRun) -> dict[str, Any] | None:
    """What the robot perceived and how the views were aligned (perceived runs only)."""
    if sr.workspace is None or sr.twin is None:
        return None
    from glance_say_bt.trees import keys
    from glance_say_bt.trees.perception import AlignViews

    record = dict(sr.workspace.truth_check or {})
    leaf = next((n for n in sr.session.tree.root.iterate() if isinstance(n, AlignViews)), None)
    result = sr.session.blackboard(keys.ALIGNMENT)
    record["alignment"] = None if result is None else {
        "status": result.status, "reason": result.reason, "inliers": result.inliers,
        "matches": result.matches, "assigned": len(result.assignment),
        "time_s": result.time_s}
    record["alignments"] = leaf.alignments if leaf is not None else 0
    record["track_objects"] = dict(leaf.mapping) if leaf is not None else {}
    return record


def _durations(sr: scenarios.ScenarioRun) -> dict[str, float | None]:
    task = (
        sr.outcome_s - sr.command_s
        if sr.outcome_s is not None and sr.command_s is not None
        else None
    )
    start_d = sr.trace[0].distance_m if sr.trace else None
    return {
        "command_heard_s": sr.command_s,
        "outcome_s": sr.outcome_s,
        "task_s": task,
        "back_home_s": sr.end_s,
        "tcp_to_target_at_start_m": start_d,
        "tcp_to_target_at_command_m": sr.command_distance_m,
    }


def _write_report(
    sr: scenarios.ScenarioRun, result: DemoResult, path: Path, recorder: FrameRecorder | None
) -> Path:
    payload = {
        "scenario": result.scenario,
        "world": result.world,
        "success": result.ok,
        "judgement": result.why,
        "outcome": result.outcome,
        "sim_s": result.sim_s,
        "wall_s": result.wall_s,
        "durations": _durations(sr),
        "said": [[t, text] for t, text in sr.dialogue.said],
        "heard": [[u.t_s, u.text] for u in sr.dialogue.heard],
        "speech": _speech_record(sr),
        "perception": _perception_record(sr),
        "triggers_fired": [[t, text] for t, text in sr.fired],
        "frames": result.frames,
        "render_s": recorder.render_s if recorder is not None else 0.0,
        "no_frames_because": result.rendering,
        "files": {k: str(v) for k, v in result.files.items()},
        "errors": [[t, e] for t, e in sr.session.errors],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2) + "\n")
    return path


def _render_report(
    console: Console,
    sr: scenarios.ScenarioRun,
    result: DemoResult,
    recorder: FrameRecorder | None,
) -> None:
    session = sr.session
    d = _durations(sr)
    judged = "the physics state" if sr.world == "sim" else "the scene graph"
    table = ResultTable(title="Demo report", columns=["what", "measured"], numeric=False)
    table.add("scenario", f"{sr.scenario.name} ({sr.world} world, seed {sr.seed})")
    table.add("outcome", str(session.outcome))
    table.add(f"judged from {judged}", ("success: " if result.ok else "FAILED: ") + result.why)
    _perception_rows(table, sr)
    table.add("command heard at", _fmt_s(d["command_heard_s"]))
    if d["tcp_to_target_at_command_m"] is not None and d["tcp_to_target_at_start_m"]:
        before, at = d["tcp_to_target_at_start_m"], d["tcp_to_target_at_command_m"]
        table.add(
            f"TCP to the {sr.scenario.target}: start → command",
            f"{before:.3f} m → {at:.3f} m ({1.0 - at / before:.0%} closer before the command)",
        )
    table.add("task (command → outcome)", _fmt_s(d["task_s"]))
    table.add("back waiting for a command at", _fmt_s(d["back_home_s"]))
    for t_s, text in sr.fired:
        table.add("said on an event", f"'{text}' at {t_s:.1f} s")
    rate = result.sim_s / result.wall_s if result.wall_s > 0 else float("nan")
    table.add(
        "simulated / wall time",
        f"{result.sim_s:.1f} s ({session.ticks} ticks at {session.rate_hz:g} Hz) / "
        f"{result.wall_s:.1f} s ({rate:.1f}x real time)",
    )
    if recorder is not None:
        table.add("frames", f"{result.frames} rendered in {recorder.render_s:.1f} s")
    elif result.rendering:
        table.add("frames", f"none: {result.rendering}")
    n_said = len(sr.dialogue.said)
    table.add("robot said", f"{n_said} line" + ("" if n_said == 1 else "s"))
    for line in _speech_record(sr) or ():
        table.add(f"said at {line['t_s']:.1f} s (espeak-ng)",
                  f"{line['said']!r} → heard {line['heard']!r} "
                  f"(decoded in {line['decode_s'] * 1e3:.0f} ms)")
    if session.errors:
        table.add("tick errors", "; ".join(e for _, e in session.errors))
    for what, path in result.files.items():
        note = f"  (glance-say replay {path})" if what == "run log" else ""
        table.add(what, f"{path}{note}")
    table.render(console)
    console.print("[bold green]demo succeeded[/]" if result.ok else "[bold red]demo failed[/]")


def _perception_rows(table: ResultTable, sr: scenarios.ScenarioRun) -> None:
    rec = _perception_record(sr)
    if rec is None:
        table.add("perception", "given: ego ellipses projected from the physics state")
        return
    errs = [e["centroid_m"] for e in rec["errors"].values()]
    worst = f", worst centroid error {max(errs) * 1e3:.0f} mm" if errs else ""
    missed = f"; missed {', '.join(rec['missed'])}" if rec["missed"] else ""
    table.add("robot view (wrist camera)",
              f"{len(rec['found'])} objects from {len(rec['captured'])} views{worst}{missed}; "
              f"relations from their boxes {rec['relations_right']}/{rec['relations_total']} "
              "right")
    a = rec["alignment"]
    if a is None:
        table.add("views aligned", "never (no ego frame with tracks)")
    else:
        table.add("views aligned",
                  f"{a['status']}: {a['assigned']} tracks to objects, {a['inliers']} PnP "
                  f"inliers, {a['time_s'] * 1e3:.0f} ms ({rec['alignments']} alignment"
                  f"{'' if rec['alignments'] == 1 else 's'})")


def run_interactive(
    scenario: str = "pour",
    *,
    world: str = "kinematic",
    seed: int = 0,
    console: Console | None = None,
    pace: Callable[[float], None] | None = None,
    log_path: Path | None = None,
    stream_in: TextIO | None = None,
    max_s: float = 3600.0,
    intent: str | None = None,
    registry: PrimitiveRegistry | None = None,
) -> bool:
    """A person types the commands and answers; the scenario's scripted gaze does the looking.

    Ends on "quit", or at the end of input once the robot is idle again; returns True when
    the arm is then at home (holding what it was asked to pick, perhaps).
    """
    from glance_say_bt.dialogue.io import ConsoleDialogue, Utterance

    console = console or Console()

    class _Typed(ConsoleDialogue):
        quit = False

        def poll(self) -> Utterance | None:
            utterance = super().poll()
            if utterance is not None and utterance.text.strip().lower() in ("quit", "exit"):
                self.quit = True
                return None
            return utterance

    made: list[_Typed] = []

    def typed(clock) -> _Typed:
        made.append(
            _Typed(
                clock,
                stream_in=stream_in,
                write=lambda text: console.print(f"[bold cyan]robot:[/] {text}"),
            )
        )
        return made[0]

    sr = scenarios.start(
        scenario, world=world, seed=seed, log_path=log_path, dialogue=typed, intent=intent,
        registry=registry,
    )
    talk, session = made[0], sr.session
    looks = ", ".join(f"{obj} from {t:g} s" for t, obj in sr.scenario.looks)
    console.rule(f"[bold]Glance-Say, interactive: {sr.scenario.name} ({world} world)")
    console.print(
        f"Your (simulated) eyes look at: {looks}. Type a command, e.g. "
        f"'{sr.scenario.script[0][1]}'; answer the robot's questions; say 'stop' at any time; "
        "'quit' to end."
    )
    last = None
    while not talk.quit and session.clock.now_s() < max_s:
        if talk.closed and talk._lines.empty() and session.waiting_for_command:
            break
        session.tick()
        if session.outcome and session.outcome != last and session.waiting_for_command:
            console.print(f"[dim]({session.outcome} at t = {session.clock.now_s():.1f} s)[/]")
            last = session.outcome
        if pace is not None:
            pace(session.dt_s)
    session.close()
    robot, scene = session.world.ctx.robot, sr.scene
    safe = robot.ee_pose().distance_m(robot.home_pose) < sr.tolerances.home_m
    console.print(_relations(sr))
    held = f", holding the {scene.held()}" if scene.held() else ""
    console.print(f"ended with the arm at home{held}" if safe else "ended with the arm away")
    return safe
