// glance-say live: the page's entry module (index.html loads only this). Plain ES2020
// modules, no build step, no network beyond this server.
//
// The websocket /ws carries everything (the protocol: glance_say_bt/live/server.py):
// server → page: hello, role, state, error, heard, pong (text, JSON) and camera frames
// (binary: first byte 'E' ego / 'R' robot, then a JPEG); page → server: gaze (10 Hz while
// the pointer is over the ego image; null/null = blink), say, stop, mic start/stop, ping
// (text) and the microphone's 16 kHz int16 PCM (binary, ~100 ms a message).
//
// The modules, each importing only what sits below it (no cycles):
//   shared.js      the state S, the elements ui, helpers, the message area, sending
//   connection.js  the websocket, server → page messages and frames   (→ shared)
//   panels.js      a state → the panels, and speech                   (→ connection, shared)
//   inputs.js      gaze, commands, Stop, microphone, enabled controls (→ shared)
//   ego-view.js    the ego canvas, drawn at requestAnimationFrame     (→ shared)
// This one wires the connection's events to the panels and the inputs, and starts.

import { connect, tickReconnectLabel, wire } from "./connection.js";
import { draw } from "./ego-view.js";
import {
  micConnectionLost, setupCommands, setupGaze, setupMic, showHeard, stopMic, updateControls,
} from "./inputs.js";
import { onState, renderRates, setupVoice } from "./panels.js";
import { S, expireMessages, percentile, renderMessages, sendJson, wsReady } from "./shared.js";

const PING_PERIOD_MS = 15000;

function start() {
  wire({ state: onState, controls: updateControls, closed: micConnectionLost, heard: showHeard });
  setupVoice();
  setupGaze();
  setupCommands();
  setupMic();
  updateControls();
  renderMessages();
  setInterval(() => {
    renderRates();
    expireMessages();
    tickReconnectLabel();
  }, 500);
  setInterval(() => sendJson({ type: "ping" }), PING_PERIOD_MS);
  requestAnimationFrame(draw);
  connect();
  window.addEventListener("beforeunload", () => {
    if (S.mic) stopMic(true);
  });
}

// A read-only peek for tests and the curious (nothing here is needed by the page).
window.glanceSayLive = Object.freeze({
  snapshot: () => ({
    connected: wsReady(), role: S.role, world: S.world, image: [...S.image], seq: S.seq,
    gazeSent: S.gazeSent, pending: S.pending.size, latencies: [...S.latencies],
    // micChunks: the page's total (a file-fed microphone ends itself when the file does)
    gazeP95: percentile(S.latencies, 95), micOn: !!S.mic, micChunks: S.micChunksSent,
    egoFrame: !!S.egoBitmap, messages: S.messages.map((m) => ({ text: m.text, kind: m.kind })),
  }),
});

start();
