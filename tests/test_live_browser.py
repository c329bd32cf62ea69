"""``glance-say live`` in a real browser: Debian's chromium, headless, driven by playwright.

Each test starts a fresh :class:`~glance_say_bt.live.run.LiveServer` (py_trees keeps one
blackboard per process, so one session at a time) and opens the page in a browser launched
once per module. The mouse over the ego canvas is the gaze; commands are typed into the box
labelled "command" or spoken through Chromium's fake audio capture (an espeak-ng WAV); the
checks read ``GET /state`` (the JSON window), the physics (the scene graph the world holds)
and the run log. The tests skip, naming what is missing, without chromium, playwright or
(for the microphone) espeak-ng; CI sets ``GLANCE_SAY_REQUIRE``, so there a missing chromium
fails the run instead (tests/conftest.py).

``playwright install`` is not used: the browser is Debian's ``chromium`` by its executable
path. The tests run as root in CI, hence ``--no-sandbox``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from glance_say_bt.live.config import LiveConfig
from glance_say_bt.live.run import LiveServer

try:
    from playwright.sync_api import sync_playwright
except ImportError as exc:  # pragma: no cover - a dev extra
    sync_playwright = None  # type: ignore[assignment]
    PLAYWRIGHT_MISSING = f"playwright is not installed ({exc}); pip install playwright"
else:
    PLAYWRIGHT_MISSING = ""

CHROMIUM = shutil.which("chromium")

pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install "
                       "-y chromium); the live page's browser tests need it"),
    pytest.mark.skipif(bool(PLAYWRIGHT_MISSING), reason=PLAYWRIGHT_MISSING or "-"),
]

CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
    "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
]
VIEWPORT = {"width": 1400, "height": 1000}  # the whole ego canvas on screen
KINEMATIC = LiveConfig(world="kinematic", scene="cup_under_box", matcher="keyword")
OBJECT = "cup"  # in both worlds' default scenes, and graspable (the box comes off first)
#: the leaves that move the arm (trees/arm.py, trees/safety.py); names may carry "(object)"
MOTION_LEAVES = ("MoveToPregrasp", "Approach", "Lift", "PlaceAt", "Retreat", "Carry",
                 "MoveTo", "HomeAfter", "GoHome", "SetDownHeld")


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def playwright_driver() -> Iterator[Any]:
    with sync_playwright() as p:  # type: ignore[misc]
        yield p


def launch(driver: Any, *extra_args: str) -> Any:
    return driver.chromium.launch(executable_path=CHROMIUM, headless=True,
                                  args=[*CHROMIUM_ARGS, *extra_args])


@pytest.fixture(scope="module")
def browser(playwright_driver: Any) -> Iterator[Any]:
    """Chromium with the fake microphone (its default tone): tests that need a WAV played
    launch their own."""
    b = launch(playwright_driver)
    yield b
    b.close()


class Tab:
    """One open page, with the console errors and uncaught exceptions it reported."""

    def __init__(self, context: Any, url: str) -> None:
        self.page = context.new_page()
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"console.{m.type}: {m.text}")
                     if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.goto(url)

    def snapshot(self) -> dict[str, Any]:
        return self.page.evaluate("() => window.glanceSayLive.snapshot()")

    def wait_role(self, role: str, timeout_s: float = 15.0) -> None:
        """Until the page's websocket is open and the server told it its role."""
        try:
            self.page.wait_for_function(
                "role => window.glanceSayLive && window.glanceSayLive.snapshot().connected "
                "&& window.glanceSayLive.snapshot().role === role", arg=role,
                timeout=timeout_s * 1000)
        except Exception:
            snap = self.page.evaluate("() => window.glanceSayLive ? "
                                      "window.glanceSayLive.snapshot() : null")
            pytest.fail(f"the page never became a connected {role} in {timeout_s:g} s; its "
                        f"snapshot: {snap}; page errors: {self.errors}")

    def look_at(self, state: dict[str, Any], obj: str) -> None:
        """The mouse onto ``obj``'s ellipse centre (image pixels → page pixels through the
        ego canvas' box); the page then sends it as the gaze at 10 Hz."""
        box = self.page.locator("#ego").bounding_box()
        assert box is not None, "the ego canvas is not laid out"
        width, height = state["image"]
        cx, cy = state["objects"][obj]["ellipse"][:2]
        x, y = box["x"] + cx * box["width"] / width, box["y"] + cy * box["height"] / height
        assert 0 <= x < VIEWPORT["width"] and 0 <= y < VIEWPORT["height"], \
            f"{obj} at page ({x:.0f}, {y:.0f}) is outside the viewport; canvas box {box}"
        self.page.mouse.move(x - 20, y - 10)
        self.page.mouse.move(x, y, steps=4)

    def type_command(self, text: str) -> None:
        """Into the box labelled "command" and Enter (no click: the mouse stays the gaze)."""
        box = self.page.get_by_label("command", exact=True)
        box.fill(text)
        box.press("Enter")


@pytest.fixture
def context(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport=VIEWPORT)
    yield ctx
    ctx.close()


# ------------------------------------------------------------------------------ helpers
def summary(state: dict[str, Any] | None) -> str:
    """What a failed wait last saw, short enough to read."""
    if not state:
        return "no state"
    conf = {k: v.get("confidence") for k, v in (state.get("objects") or {}).items()}
    keep = {k: state.get(k) for k in ("t", "target", "candidate", "held", "running",
                                      "question", "outcomes", "errors")}
    return f"{keep}; confidence {conf}; dialogue {(state.get('dialogue') or [])[-5:]}"


def wait_state(client: httpx.Client, what: str, predicate: Callable[[dict[str, Any]], Any],
               timeout_s: float = 20.0, period_s: float = 0.05) -> dict[str, Any]:
    """Poll ``GET /state`` until ``predicate(state)`` holds; fail naming what was awaited
    and what was last seen."""
    deadline = time.monotonic() + timeout_s
    state: dict[str, Any] | None = None
    while True:
        response = client.get("/state")
        assert response.status_code == 200, f"GET /state: {response.status_code} {response.text}"
        state = response.json()
        if predicate(state):
            return state
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}; last state: "
                        f"{summary(state)}")
        time.sleep(period_s)


def user_lines(state: dict[str, Any], text: str | None = None,
               via: str | None = None) -> list[dict[str, Any]]:
    return [d for d in state["dialogue"] if d["who"] == "user"
            and (text is None or d["text"] == text) and (via is None or d["via"] == via)]


def is_motion(running: str | None) -> bool:
    return bool(running) and running.startswith(MOTION_LEAVES)


@contextlib.contextmanager
def between_ticks(live: LiveServer) -> Iterator[Any]:
    """The world with the tick thread held off: the session's design has the tick thread
    alone touch the tree and the physics, so a test reads them under its tick lock."""
    with live.session._tick_lock:
        yield live.session.world


def look_until_target(tab: Tab, client: httpx.Client, obj: str) -> dict[str, Any]:
    state = client.get("/state").json()
    assert obj in state["objects"], f"no {obj} in the scene: {sorted(state['objects'])}"
    tab.look_at(state, obj)
    return wait_state(client, f"{obj} as the target with confidence >= 0.5 (the mouse is "
                      "on it)", lambda s: s["target"] == obj
                      and s["objects"][obj]["confidence"] >= 0.5, timeout_s=15.0)


def command_and_confirm(tab: Tab, client: httpx.Client, obj: str, *,
                        yes_button: bool = False) -> dict[str, Any]:
    """Look at ``obj``, type "pick it up", and answer "yes" to the robot's question (typed,
    or with the page's Yes button)."""
    look_until_target(tab, client, obj)
    tab.type_command("pick it up")
    state = wait_state(client, "the robot's question after 'pick it up'",
                       lambda s: s["question"], timeout_s=15.0)
    assert obj in state["question"], f"the robot asks about another object: {summary(state)}"
    assert user_lines(state, "pick it up", "text"), f"the typed line: {summary(state)}"
    if yes_button:
        tab.page.locator("#reply-yes").click()
    else:
        tab.type_command("yes")
    wait_state(client, "the answer 'yes' heard", lambda s: user_lines(s, "yes"), timeout_s=5.0)
    return state


def wait_done_holding(client: httpx.Client, obj: str, timeout_s: float = 40.0) -> dict:
    state = wait_state(client, f"{obj} held and an outcome 'done'",
                       lambda s: s["held"] == obj and any(o["status"] == "done"
                                                          for o in s["outcomes"]),
                       timeout_s=timeout_s)
    done = [o for o in state["outcomes"] if o["status"] == "done"]
    assert done[-1]["command"] == "pick it up", f"outcomes: {state['outcomes']}"
    assert not [o for o in state["outcomes"] if o["status"] != "done"], \
        f"a command failed on the way: {state['outcomes']}"
    return state


def assert_page_clean(tab: Tab, state: dict[str, Any]) -> None:
    assert not tab.errors, f"the page reported errors: {tab.errors}"
    assert not state["errors"], f"the session reported errors: {state['errors']}"


# ------------------------------------------------------------------------------ the tests
def test_look_type_confirm_and_the_cup_is_held(context: Any) -> None:
    """Kinematic world: the mouse on the cup makes it the target, "pick it up" + "yes" typed
    in the page, and /state and the scene graph say the cup is held; no page errors."""
    with LiveServer(KINEMATIC) as live, httpx.Client(base_url=live.url, timeout=5.0) as client:
        tab = Tab(context, live.url)
        tab.wait_role("controller")
        command_and_confirm(tab, client, OBJECT)
        state = wait_done_holding(client, OBJECT)
        with between_ticks(live) as world:
            assert world.ctx.scene.held() == OBJECT, "the scene graph does not hold the cup"
        held_rows = [r for r in state["scene"] if r["relation"] == "held"]
        assert [r["id"] for r in held_rows] == [OBJECT], f"scene: {state['scene']}"
        snap = tab.snapshot()
        assert snap["gazeSent"] > 0 and snap["latencies"], f"gaze was not timed: {snap}"
        # the page shows what /state says
        tab.page.wait_for_function(
            "() => document.getElementById('outcomes').textContent.includes('done')",
            timeout=5000)
        assert_page_clean(tab, state)


@pytest.mark.slow
def test_the_twin_holds_the_cup_and_the_page_shows_its_cameras(context: Any,
                                                                tmp_path: Path) -> None:
    """The MuJoCo twin: the cup looked at, "pick it up" typed and answered with the page's
    Yes button; /state and the physics (the twin's scene graph read from MuJoCo) hold the
    cup, and the page got ego and robot frames (a screenshot lands in tmp_path)."""
    from glance_say_bt.sim.gl import rendering_available

    ok, why = rendering_available()
    if not ok:
        pytest.skip(f"the twin's cameras need OpenGL: {why}")
    with LiveServer(LiveConfig(world="sim", matcher="keyword")) as live, \
            httpx.Client(base_url=live.url, timeout=5.0) as client:
        tab = Tab(context, live.url)
        tab.wait_role("controller")
        wait_state(client, "the first ego and robot frames",
                   lambda s: s["frames"].get("ego", 0) > 0 and s["frames"].get("robot", 0) > 0)
        command_and_confirm(tab, client, OBJECT, yes_button=True)
        state = wait_done_holding(client, OBJECT, timeout_s=45.0)
        with between_ticks(live) as world:
            touching = world.twin.robot.holding()  # the object touching both fingers
            truth = world.truth()  # the twin's scene graph, read from the physics
        assert touching == OBJECT, f"the fingers' contacts hold {touching!r}, not the cup"
        assert truth.held() == OBJECT, \
            f"the twin's scene graph (LiveWorld.truth()) holds {truth.held()!r}, not the cup"
        tab.page.wait_for_function("() => window.glanceSayLive.snapshot().egoFrame",
                                   timeout=5000)
        robot_px = tab.page.evaluate("() => document.getElementById('robot-view').naturalWidth")
        assert robot_px > 0, "the robot view never showed a frame"
        # the ego canvas shows the camera image, not the plain background: many colours
        colours = tab.page.evaluate("""() => {
            const c = document.getElementById('ego');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            const seen = new Set();
            for (let i = 0; i < d.length; i += 4 * 97) seen.add((d[i] >> 3) << 10 |
                (d[i + 1] >> 3) << 5 | d[i + 2] >> 3);
            return seen.size;
        }""")
        assert colours > 50, f"the ego canvas looks blank ({colours} colours)"
        shot = tmp_path / "live-sim.png"
        tab.page.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 10_000, "the screenshot is empty"
        if os.environ.get("GLANCE_SAY_DOCS_IMG"):  # the README's picture: this screenshot
            shutil.copyfile(shot, Path(os.environ["GLANCE_SAY_DOCS_IMG"]) / "live.png")
        assert state["metrics"]["ego_fps"] and state["metrics"]["robot_fps"], state["metrics"]
        assert_page_clean(tab, state)


def test_spoken_command_through_the_microphone(playwright_driver: Any,
                                               tmp_path: Path) -> None:
    """The microphone path: Chromium's fake capture plays an espeak-ng WAV of "pick it up"
    into the page's microphone; the server hears it (pocketsphinx on the registry grammar)
    as a user line via "speech", the robot asks, "yes" is typed, and the cup is held.

    The WAV is played once (``%noloop``, Chromium's FileSource option); should a build loop
    it anyway, the microphone is switched off as soon as the line is heard, and a repeat
    heard before that is tolerated (only the first "pick it up" is checked)."""
    from glance_say_bt.dialogue.audio import Audio, write_wav
    from glance_say_bt.dialogue.voice import as_heard, espeak_available, synthesize

    if not espeak_available():
        pytest.skip("espeak-ng is not installed (apt-get install -y espeak-ng); the "
                    "microphone test speaks its command with it")
    # a quiet room's noise floor under the words: pocketsphinx misreads synthetic speech's
    # exact digital zeros (glance_say_bt.dialogue.voice.as_heard)
    wav = write_wav(tmp_path / "pick-it-up.wav", as_heard(Audio.concatenate(
        [Audio.silence(0.5), synthesize("pick it up"), Audio.silence(0.5)]), snr_db=45))
    b = launch(playwright_driver, f"--use-file-for-fake-audio-capture={wav}%noloop")
    context = b.new_context(viewport=VIEWPORT)
    try:
        with LiveServer(KINEMATIC) as live, \
                httpx.Client(base_url=live.url, timeout=5.0) as client:
            tab = Tab(context, live.url)
            tab.wait_role("controller")
            look_until_target(tab, client, OBJECT)
            # Enter on the focused button, not a click: the mouse stays on the cup, so "it"
            # is the cup when the word is said
            tab.page.locator("#mic").press("Enter")
            tab.page.wait_for_function("() => window.glanceSayLive.snapshot().micOn",
                                       timeout=10000)
            state = wait_state(client, "'pick it up' heard via speech and the robot's "
                               "question", lambda s: user_lines(s, via="speech")
                               and s["question"], timeout_s=20.0)
            snap = tab.snapshot()
            chunks = snap["micChunks"]  # the page's total: the file's end stops the microphone
            if snap["micOn"]:
                tab.page.locator("#mic").press("Enter")  # off: a looping file is not heard again
            assert chunks > 0, "the page sent no microphone audio"
            heard = user_lines(state, via="speech")
            assert heard[0]["text"] == "pick it up", f"heard: {heard}"
            assert OBJECT in state["question"], summary(state)
            tab.type_command("yes")
            state = wait_done_holding(client, OBJECT)
            with between_ticks(live) as world:
                assert world.ctx.scene.held() == OBJECT
            assert_page_clean(tab, state)
    finally:
        context.close()
        b.close()


def stop_mid_motion(live: LiveServer, client: httpx.Client, press_stop: Callable[[], None]
                    ) -> tuple[dict[str, Any], float]:
    """With a task started, wait until the arm moves, press Stop; the state that shows the
    outcome "stopped", and the session time at which the stop reached the server."""
    from glance_say_bt.robot.backend import GoalStatus

    # a motion leaf may run a tick or two before its motion is sent (its search runs off
    # the tick, issue 24): wait for the robot's own goal to be RUNNING
    deadline, moving = time.monotonic() + 20.0, False
    while not moving:
        assert time.monotonic() < deadline, "no motion reached the robot within 20 s"
        wait_state(client, "a motion leaf running", lambda s: is_motion(s["running"]))
        with between_ticks(live) as world:
            moving = world.ctx.robot.goal_status() == GoalStatus.RUNNING
        if not moving:
            time.sleep(0.05)
    press_stop()
    state = wait_state(client, "the Stop button's 'stop' heard", lambda s: user_lines(
        s, "stop", "button"), timeout_s=5.0)
    stop_t = user_lines(state, "stop", "button")[0]["t"]
    state = wait_state(client, "the outcome 'stopped'", lambda s: any(
        "stopped" in (o["status"], o["reason"]) for o in s["outcomes"]), timeout_s=20.0)
    assert not [o for o in state["outcomes"] if o["status"] == "done"], \
        f"the task finished before the stop: {state['outcomes']}"
    assert state["held"] is None, f"the stop set nothing down: {summary(state)}"
    return state, stop_t


MOTION_COMMANDS = ("move_to", "move_velocity", "home")


def assert_stop_within_one_tick(log_path: Path, stop_t: float, rate_hz: float) -> None:
    """The run log's check of "halts the arm within one tick": the tick that heard the
    button's "stop" (its ``heard`` lists it) is the first tick after the stop reached the
    server (its time at most one period after the stop line's), and it carries a robot
    "stop" command; and the arm had been sent moving after the "yes" and not stopped since
    (with :func:`stop_mid_motion`'s reading of the robot's goal as RUNNING just before the
    press, the stop came mid-motion). Plan-expanded leaves are built after the log's header,
    so the check reads the robot commands, not the node names."""
    from glance_say_bt.trees.runlog import LoggedRun

    run = LoggedRun.load(log_path)
    heard = [i for i, r in enumerate(run.ticks) if "stop" in r["heard"]]
    assert heard, "no tick heard the stop"
    i = heard[0]
    tick = run.ticks[i]
    dt = 1.0 / rate_hz
    assert stop_t - 1e-6 <= tick["t_s"] <= stop_t + dt + 1e-6, \
        f"the stop reached the server at t={stop_t} but tick {tick['tick']} (t={tick['t_s']}) " \
        "heard it: more than one tick later"
    commands = [c["command"] for c in tick["robot"]]
    assert "stop" in commands, \
        f"tick {tick['tick']} heard the stop but told the robot {commands}, not stop"
    yes = [j for j, r in enumerate(run.ticks[:i]) if "yes" in r["heard"]]
    assert yes, "no tick before the stop heard the 'yes'"
    since = [c["command"] for r in run.ticks[yes[-1]:i] for c in r["robot"]]
    assert any(c in MOTION_COMMANDS for c in since), \
        f"the arm was never sent moving between the 'yes' and the stop: {since}"
    assert "stop" not in since[max(k for k, c in enumerate(since) if c in MOTION_COMMANDS):], \
        f"the arm had already been stopped before the Stop button: {since}"


def test_stop_mid_motion_halts_the_arm_within_one_tick(context: Any, tmp_path: Path) -> None:
    """Stop pressed in the page while the arm moves to the cup: the robot is told to stop on
    the tick that hears it, which is the first tick after the press reached the server (the
    run log: :func:`assert_stop_within_one_tick`); then the outcome is "stopped"."""
    log_path = tmp_path / "live.jsonl"
    config = LiveConfig(world="kinematic", scene="cup_under_box", matcher="keyword",
                        log_path=log_path)
    with LiveServer(config) as live, httpx.Client(base_url=live.url, timeout=5.0) as client:
        tab = Tab(context, live.url)
        tab.wait_role("controller")
        command_and_confirm(tab, client, OBJECT)
        state, stop_t = stop_mid_motion(live, client, lambda: tab.page.locator("#stop").click())
        assert_page_clean(tab, state)
    assert_stop_within_one_tick(log_path, stop_t, config.rate_hz)


def test_a_second_tab_watches_and_its_stop_still_stops(context: Any, tmp_path: Path) -> None:
    """Two tabs: the first controls, the second watches (the page says so; its command box
    is disabled, its gaze is not taken), and the watcher's Stop still stops the arm."""
    log_path = tmp_path / "live.jsonl"
    config = LiveConfig(world="kinematic", scene="cup_under_box", matcher="keyword",
                        log_path=log_path)
    with LiveServer(config) as live, httpx.Client(base_url=live.url, timeout=5.0) as client:
        controller = Tab(context, live.url)
        controller.wait_role("controller")
        watcher = Tab(context, live.url)
        watcher.wait_role("watcher")
        page = watcher.page
        assert page.locator("#watcher-note").is_visible(), "the page does not say it watches"
        assert "watcher" in page.locator("#role").inner_text()
        assert page.get_by_label("command", exact=True).is_disabled(), \
            "the watcher's command box is enabled"
        assert page.locator("#mic").is_disabled(), "the watcher's microphone is enabled"
        # the watcher's mouse is not the gaze
        state = client.get("/state").json()
        watcher.look_at(state, "bowl")
        time.sleep(0.5)
        assert watcher.snapshot()["gazeSent"] == 0, "a watcher sent gaze samples"
        command_and_confirm(controller, client, OBJECT)
        assert page.locator("#stop").is_enabled(), \
            "the watcher's Stop button is disabled (the protocol: anyone may stop the arm)"
        state, stop_t = stop_mid_motion(live, client, lambda: page.locator("#stop").click(
            timeout=3000))
        assert_page_clean(controller, state)
        assert not watcher.errors, f"the watcher page reported errors: {watcher.errors}"
    assert_stop_within_one_tick(log_path, stop_t, config.rate_hz)
