// glance-say live, shared: the page's one state object (S), its elements (ui), small
// formatting helpers, the message area (id="message") and the send primitives.
//
// Its own module because every other module reads and writes this state and reports into
// the message area; it imports nothing, so it sits under all the others and the imports
// have no cycles. (The page: live.js wires connection.js, panels.js, inputs.js and
// ego-view.js together; the protocol is glance_say_bt/live/server.py's.)

export const BACKOFF_MIN_MS = 500; // the first reconnect waits this long (doubling after)
const MAX_MESSAGES = 5;
const INFO_TTL_MS = 6000;

export const $ = (id) => document.getElementById(id);
export const ui = {
  connection: $("connection"), role: $("role"), world: $("world"), clock: $("clock"),
  voice: $("voice"), stop: $("stop"), watcherNote: $("watcher-note"),
  ego: $("ego"), egoHint: $("ego-hint"),
  questionBox: $("question-box"), question: $("question"), quick: $("quick-replies"),
  yes: $("reply-yes"), no: $("reply-no"),
  form: $("command-form"), command: $("command"), send: $("send"),
  mic: $("mic"), micLevel: $("mic-level"), micStatus: $("mic-status"),
  message: $("message"),
  robot: $("robot-view"), robotNote: $("robot-note"),
  tickP99: $("tick-p99"), rtf: $("rtf"), egoFps: $("ego-fps"), robotFps: $("robot-fps"),
  gazeLatency: $("gaze-latency"), lagged: $("lagged"),
  dialogue: $("dialogue"), tree: $("tree"), running: $("running"), scene: $("scene"),
  outcomes: $("outcomes"),
};
export const S = {
  ws: null,
  open: false,
  role: null, // "controller" | "watcher" | null (not told yet)
  world: null,
  image: [640, 480],
  robotImage: null,
  state: null,
  gotState: false, // a state arrived on this connection (gaze seq is in step)
  // ego frames
  egoBitmap: null, egoDecoding: false, egoPending: null, egoBadFrames: 0,
  robotUrl: null, robotLoading: false, robotPending: null,
  egoTimes: [], robotTimes: [],
  // gaze
  seq: 0, pending: new Map(), latencies: [],
  pointer: { inside: false, x: null, y: null, everEntered: false },
  spaceHeld: false, gazeSent: 0, micChunksSent: 0, // every microphone chunk this page sent
  // connection
  backoff: BACKOFF_MIN_MS, reconnectTimer: null, reconnectAt: 0, everConnected: false,
  // microphone
  mic: null, micBusy: false,
  // speech
  voiceOn: true, spoken: new Set(), spokenText: new Map(), firstDialogue: true, lastQuestion: null,
  // panels
  sig: {}, seenErrors: new Set(), messages: [],
};

// --------------------------------------------------------------------------------------
// small helpers

export const now = () => performance.now();
export const isNum = (v) => typeof v === "number" && Number.isFinite(v);
export const clamp01 = (v) => (isNum(v) ? Math.min(1, Math.max(0, v)) : 0);
export const str = (v) => (v === null || v === undefined ? "" : String(v));

export function node(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined && text !== null) e.textContent = String(text);
  return e;
}

export function fmtTime(t) {
  if (!isNum(t)) return "";
  const m = Math.floor(t / 60);
  const s = t - 60 * m;
  return `${m}:${s.toFixed(1).padStart(4, "0")}`;
}

export function fmtNum(v, digits, unit = "") {
  return isNum(v) ? `${v.toFixed(digits)}${unit}` : "—";
}

export function validSize(v) {
  return Array.isArray(v) && v.length === 2 && v.every((n) => Number.isInteger(n) && n >= 16 && n <= 4096);
}

export function percentile(values, p) {
  if (values.length === 0) return NaN;
  const sorted = [...values].sort((a, b) => a - b);
  const i = Math.min(sorted.length - 1, Math.max(0, Math.ceil((p / 100) * sorted.length) - 1));
  return sorted[i];
}

export function noteArrival(times) {
  const t = now();
  times.push(t);
  while (times.length && t - times[0] > 2000) times.shift();
}

export function rate(times) {
  const t = now();
  while (times.length && t - times[0] > 2000) times.shift();
  if (times.length < 3) return times.length ? NaN : 0;
  return ((times.length - 1) / (t - times[0])) * 1000;
}

export function isTextField(t) {
  if (!t || !(t instanceof Element)) return false;
  if (t.isContentEditable) return true;
  if (t.tagName === "TEXTAREA" || t.tagName === "SELECT") return true;
  if (t.tagName === "INPUT") {
    const type = (t.getAttribute("type") || "text").toLowerCase();
    return !["button", "submit", "reset", "checkbox", "radio", "range", "color"].includes(type);
  }
  return false;
}

// --------------------------------------------------------------------------------------
// messages (id="message")

export function showMessage(text, kind = "error") {
  text = str(text).slice(0, 500) || "(empty message)";
  const t = now();
  const same = S.messages.find((m) => m.text === text && m.kind === kind);
  if (same) {
    same.count += 1;
    same.at = t;
    same.wall = new Date();
  } else {
    S.messages.push({ text, kind, count: 1, at: t, wall: new Date() });
    while (S.messages.length > MAX_MESSAGES) S.messages.shift();
  }
  renderMessages();
}

export function expireMessages() {
  const t = now();
  const before = S.messages.length;
  S.messages = S.messages.filter((m) => m.kind === "error" || t - m.at < INFO_TTL_MS);
  if (S.messages.length !== before) renderMessages();
}

export function renderMessages() {
  const frag = document.createDocumentFragment();
  for (const m of [...S.messages].reverse()) {
    const row = node("div", `msg ${m.kind}`);
    row.appendChild(node("span", "msg-text", m.count > 1 ? `${m.text} (×${m.count})` : m.text));
    row.appendChild(node("span", "msg-time", m.wall.toLocaleTimeString()));
    const dismiss = node("button", "", "Dismiss");
    dismiss.type = "button";
    dismiss.addEventListener("click", () => {
      S.messages = S.messages.filter((x) => x !== m);
      renderMessages();
    });
    row.appendChild(dismiss);
    frag.appendChild(row);
  }
  ui.message.replaceChildren(frag);
}

// --------------------------------------------------------------------------------------
// sending (every input module sends through these; the connection module owns S.ws)

export function wsReady() {
  return !!(S.ws && S.open && S.ws.readyState === WebSocket.OPEN);
}

export function canControl() {
  return wsReady() && S.role === "controller";
}

export function sendJson(obj) {
  if (!wsReady()) return false;
  try {
    S.ws.send(JSON.stringify(obj));
    return true;
  } catch (err) {
    console.warn("live: send failed", err);
    return false;
  }
}
