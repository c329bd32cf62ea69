// glance-say live, inputs: everything the person does — the gaze (the mouse over the ego
// image, 10 Hz; Space held = blink), the command box and the quick replies, Stop (button
// and Escape, from every tab), the microphone (16 kHz int16 PCM through mic-worklet.js) —
// and which of those controls are enabled for this tab's connection and role.
//
// Its own module because it is the page's write side: every page → server message except
// ping starts here. It imports only shared.js.

import {
  S, canControl, isNum, isTextField, now, sendJson, showMessage, str, ui, wsReady,
} from "./shared.js";

const GAZE_PERIOD_MS = 100; // 10 Hz
const MAX_PENDING = 400; // gaze samples waiting for a state that took them
const MAX_WS_BUFFER = 1 << 20; // drop microphone chunks rather than queue > 1 MiB
const WORKLET_URL = new URL("./mic-worklet.js", import.meta.url).href;

// --------------------------------------------------------------------------------------
// page → server: gaze

function toImagePx(ev) {
  const r = ui.ego.getBoundingClientRect();
  if (!(r.width > 0 && r.height > 0)) return null;
  const [w, h] = S.image;
  const x = ((ev.clientX - r.left) * w) / r.width;
  const y = ((ev.clientY - r.top) * h) / r.height;
  if (!(x >= 0 && x < w && y >= 0 && y < h)) return null;
  // one decimal, always inside [0, w) × [0, h)
  return [Math.min(Math.floor(x * 10) / 10, w - 0.1), Math.min(Math.floor(y * 10) / 10, h - 0.1)];
}

function onPointer(ev) {
  const p = toImagePx(ev);
  if (!p) {
    leaveImage();
    return;
  }
  S.pointer.inside = true;
  S.pointer.x = p[0];
  S.pointer.y = p[1];
  if (!S.pointer.everEntered) {
    S.pointer.everEntered = true;
    setTimeout(() => ui.egoHint.classList.add("faded"), 2500);
  }
}

function leaveImage() {
  if (!S.pointer.inside) return;
  S.pointer.inside = false;
  S.pointer.x = S.pointer.y = null;
  if (!S.spaceHeld) sendGaze(null, null); // one blink; then nothing until it comes back
}

function sendGaze(x, y) {
  if (!canControl() || !S.gotState) return;
  S.seq += 1;
  if (!sendJson({ type: "gaze", x, y, seq: S.seq })) return;
  S.gazeSent += 1;
  S.pending.set(S.seq, now());
  while (S.pending.size > MAX_PENDING) S.pending.delete(S.pending.keys().next().value);
}

function gazeTick() {
  if (S.spaceHeld) sendGaze(null, null);
  else if (S.pointer.inside && S.pointer.x !== null) sendGaze(S.pointer.x, S.pointer.y);
}

export function setupGaze() {
  ui.ego.addEventListener("pointerenter", onPointer);
  ui.ego.addEventListener("pointermove", onPointer);
  ui.ego.addEventListener("pointerdown", onPointer);
  ui.ego.addEventListener("pointerleave", leaveImage);
  ui.ego.addEventListener("pointercancel", leaveImage);
  setInterval(gazeTick, GAZE_PERIOD_MS);
}

// --------------------------------------------------------------------------------------
// page → server: say, stop

function say(text) {
  text = str(text).trim();
  if (!text) return false;
  if (!canControl()) {
    showMessage(S.role === "watcher" ? "This tab is watching; commands go from the tab that controls."
      : "Not connected: the command was not sent.", "warn");
    return false;
  }
  return sendJson({ type: "say", text });
}

function sendStop() {
  ui.stop.classList.add("flash");
  setTimeout(() => ui.stop.classList.remove("flash"), 250);
  // every tab may stop the arm, watchers too (the server takes "stop" from any tab)
  if (wsReady() && sendJson({ type: "stop" })) {
    showMessage("Stop sent.", "info");
    return;
  }
  // the websocket is down: try the JSON window so a Stop is never silently lost
  fetch("/stop", { method: "POST" }).then((r) => {
    showMessage(r.ok ? "Stop sent (over HTTP; the live connection is down)."
      : `Stop was refused (HTTP ${r.status}).`, r.ok ? "info" : "error");
  }, () => showMessage("Stop could NOT be sent: the server cannot be reached.", "error"));
}

export function setupCommands() {
  ui.form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    if (say(ui.command.value)) ui.command.value = "";
    ui.command.focus();
  });
  ui.yes.addEventListener("click", () => say("yes"));
  ui.no.addEventListener("click", () => say("no"));
  ui.stop.addEventListener("click", sendStop);

  document.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape" || ev.key === "Esc") {
      ev.preventDefault();
      if (!ev.repeat) sendStop();
      return;
    }
    if ((ev.code === "Space" || ev.key === " ") && !isTextField(ev.target)) {
      ev.preventDefault(); // no page scroll, no button press: Space is the blink
      if (!S.spaceHeld) {
        S.spaceHeld = true;
        sendGaze(null, null);
      }
    }
  });
  document.addEventListener("keyup", (ev) => {
    if (ev.code === "Space" || ev.key === " ") {
      if (!isTextField(ev.target)) ev.preventDefault();
      S.spaceHeld = false;
    }
  });
  window.addEventListener("blur", () => { S.spaceHeld = false; });
}

// --------------------------------------------------------------------------------------
// the microphone

function setMicStatus(text, bad = false) {
  ui.micStatus.textContent = text;
  ui.micStatus.classList.toggle("bad", bad);
}

function micUi(on) {
  ui.mic.classList.toggle("on", on);
  ui.mic.setAttribute("aria-pressed", String(on));
  ui.mic.textContent = on ? "Microphone ON" : "Microphone: off";
  ui.mic.title = on ? "The microphone is on: click to switch it off" : "Click to speak commands";
  ui.micLevel.classList.toggle("on", on);
  if (!on) ui.micLevel.firstElementChild.style.width = "0";
}

function micError(err) {
  const name = err && err.name;
  if (name === "NotAllowedError" || name === "SecurityError" || name === "PermissionDeniedError") {
    return "Microphone permission was denied. You can still type commands; to speak, allow the microphone for this page in the browser.";
  }
  if (name === "NotFoundError" || name === "DevicesNotFoundError" || name === "OverconstrainedError") {
    return "No microphone was found. You can still type commands.";
  }
  if (name === "NotReadableError" || name === "TrackStartError") {
    return "The microphone is in use by another program or cannot be read.";
  }
  return `The microphone could not start: ${err && err.message ? err.message : err}`;
}

async function startMic() {
  if (S.mic || S.micBusy) return;
  if (!canControl()) {
    setMicStatus("Only the tab that controls the robot can use the microphone.", true);
    return;
  }
  if (!navigator.mediaDevices || typeof navigator.mediaDevices.getUserMedia !== "function") {
    setMicStatus("This page cannot use a microphone here (it needs localhost or https). You can still type commands.", true);
    return;
  }
  const AC = window.AudioContext || window.webkitAudioContext;
  if (!AC || typeof window.AudioWorkletNode !== "function") {
    setMicStatus("This browser has no AudioWorklet, so the microphone cannot be used. You can still type commands.", true);
    return;
  }
  S.micBusy = true;
  ui.mic.classList.add("busy");
  setMicStatus("Asking for the microphone…");
  let stream = null;
  let ac = null;
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      // the browser's echo cancelling, noise suppression and gain control distort what the
      // offline recogniser hears ("pick it up" came through as "pick it on that"); the
      // server's voice-activity detection copes with the room's noise instead
      audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
    });
  } catch (err) {
    S.micBusy = false;
    ui.mic.classList.remove("busy");
    setMicStatus(micError(err), true);
    return;
  }
  try {
    ac = new AC();
    await ac.audioWorklet.addModule(WORKLET_URL);
    if (!canControl()) throw new Error("the connection closed or this tab no longer controls");
    const src = ac.createMediaStreamSource(stream);
    const worklet = new AudioWorkletNode(ac, "pcm16-downsampler", {
      numberOfInputs: 1, numberOfOutputs: 1, outputChannelCount: [1],
    });
    const m = { stream, ac, src, worklet, chunks: 0, dropped: 0, onFlushed: null, rate: ac.sampleRate };
    worklet.port.onmessage = (e) => onMicMessage(m, e.data);
    if (!sendJson({ type: "mic", state: "start" })) throw new Error("not connected");
    src.connect(worklet);
    worklet.connect(ac.destination); // silent: the worklet writes no output; this keeps it pulled
    if (ac.state === "suspended") await ac.resume();
    for (const track of stream.getAudioTracks()) {
      track.addEventListener("ended", () => {
        if (S.mic === m) {
          stopMic(true);
          setMicStatus("The microphone went away.", true);
        }
      });
    }
    S.mic = m;
    micUi(true);
    setMicStatus(`Listening (${m.rate} Hz → 16 kHz).`);
  } catch (err) {
    for (const track of stream.getTracks()) track.stop();
    if (ac) ac.close().catch(() => {});
    setMicStatus(micError(err), true);
  } finally {
    S.micBusy = false;
    ui.mic.classList.remove("busy");
  }
}

function onMicMessage(m, data) {
  if (!data || typeof data !== "object") return;
  if (data.type === "flushed") {
    if (m.onFlushed) m.onFlushed();
    return;
  }
  if (data.type !== "pcm" || !(data.pcm instanceof ArrayBuffer)) return;
  if (!canControl()) return;
  if (S.ws.bufferedAmount > MAX_WS_BUFFER) {
    m.dropped += 1;
    return;
  }
  try {
    S.ws.send(data.pcm);
    m.chunks += 1;
    S.micChunksSent += 1;
  } catch (err) {
    m.dropped += 1;
  }
  if (isNum(data.level)) {
    const pct = Math.min(100, Math.round(Math.sqrt(data.level) * 140));
    ui.micLevel.firstElementChild.style.width = `${pct}%`;
  }
}

export async function stopMic(notify = true) {
  const m = S.mic;
  if (!m) return;
  S.mic = null;
  micUi(false);
  try { m.src.disconnect(); } catch (err) { /* already */ }
  if (notify && wsReady()) {
    // the worklet posts what it still holds, then the server hears "stop"
    await new Promise((resolve) => {
      const timer = setTimeout(resolve, 400);
      m.onFlushed = () => { clearTimeout(timer); resolve(); };
      try { m.worklet.port.postMessage("stop"); } catch (err) { resolve(); }
    });
    sendJson({ type: "mic", state: "stop" });
  }
  m.worklet.port.onmessage = null;
  for (const track of m.stream.getTracks()) track.stop();
  try { await m.ac.close(); } catch (err) { /* closed */ }
  if (notify) setMicStatus(`Microphone off (${m.chunks} chunks sent${m.dropped ? `, ${m.dropped} dropped` : ""}).`);
}

// The websocket closed: a running (or starting) microphone is switched off.
export function micConnectionLost() {
  if (S.mic || S.micBusy) {
    stopMic(false);
    setMicStatus("The microphone was switched off: the connection closed.", true);
  }
}

// The server recognised speech.
export function showHeard(text) {
  setMicStatus(`Heard: “${text}”`);
}

export function setupMic() {
  ui.mic.addEventListener("click", () => {
    if (S.mic) stopMic(true);
    else startMic();
  });
}

// --------------------------------------------------------------------------------------
// the controls follow the connection and the role

export function updateControls() {
  const control = canControl();
  const watcher = wsReady() && S.role === "watcher";
  for (const el of [ui.command, ui.send, ui.mic, ui.yes, ui.no]) el.disabled = !control;
  ui.stop.disabled = false; // Stop works from every tab, and over HTTP when disconnected
  ui.watcherNote.hidden = !watcher;
  ui.command.placeholder = control ? "e.g. pick up the cup"
    : watcher ? "another tab controls the robot" : "not connected";
  if (S.role) {
    ui.role.textContent = `role: ${S.role}`;
    ui.role.className = `pill pill-${S.role}`;
  } else {
    ui.role.textContent = "role: —";
    ui.role.className = "pill";
  }
  if (!control && S.mic) stopMic(wsReady());
}
