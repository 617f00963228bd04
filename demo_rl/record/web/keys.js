// demo-rl keyboard bridge for the recording page (served by viser).
//
// viser has no key-up events and binds WASD / arrow keys to camera moves, so this script:
//   * listens to keydown/keyup on `window` in the capture phase (it runs before any viser listener, also
//     after the user clicked the 3D canvas) and swallows the driving and shortcut keys
//     (preventDefault + stopImmediatePropagation), so viser's camera never sees them;
//   * sends the set of held driving keys (`KeyboardEvent.code`) to demo-rl's key bridge over a second
//     websocket on every change, plus a heartbeat every `heartbeatMs` so a stale or closed tab is detected
//     (the bridge accepts the handshake only with this page's Origin, and the first message only with the
//     token below);
//   * releases all keys (sends an empty set) on window blur, when the tab is hidden, and on pagehide /
//     beforeunload;
//   * forwards shortcut keys (R, Backspace, X, N, ...) as one-shot events;
//   * connects once the page renders again after the scene (two animation frames), reconnects with back-off,
//     and shows a small badge: connecting / driving / watching / disconnected (bottom left, right of viser's
//     axis gizmo); a key pressed before the connection is open is counted and the badge says it was not sent;
//   * tells the page's loading notice (loading.js, if present) that the scene has arrived: viser sends this
//     script after the scene.
//
// Python (demo_rl/record/page.py) reads this file as package data (demo_rl/record/web/keys.js), appends
// `installDemoRlKeys({...});` with the per-client token and the bridge URL, and sends the result to the page
// as viser's RunJavascriptMessage. Installing again (viser reconnected and sent a fresh script) disposes the
// previous instance first.
//
// config: {token: string, url: string|null, port: number, driveCodes: string[], eventCodes: string[],
//          heartbeatMs: number, showBadge: boolean}

function installDemoRlKeys(config) {
  "use strict";
  const root = window;
  if (root.__demoRlKeys && typeof root.__demoRlKeys.dispose === "function") {
    root.__demoRlKeys.dispose();
  }

  const url = config.url || "ws://" + location.hostname + ":" + config.port;
  const driveCodes = new Set(config.driveCodes);
  const eventCodes = new Set(config.eventCodes);
  const held = new Set();
  const NO_RECONNECT = new Set([4001, 4002, 4003]); // unknown token / replaced / unregistered
  let seq = 0;
  let ws = null;
  let role = "connecting";
  let disposed = false;
  let retryMs = 100;
  let retryTimer = null;
  let badge = null;
  let missed = 0; // keys pressed before the bridge connection was open

  const now = () => performance.timeOrigin + performance.now(); // ms since epoch, sub-ms

  function isTextEntry(el) {
    if (!(el instanceof Element)) return false;
    if (el.isContentEditable) return true;
    const tag = el.tagName;
    if (tag === "TEXTAREA" || tag === "SELECT") return true;
    if (tag !== "INPUT") return false;
    const type = (el.getAttribute("type") || "text").toLowerCase();
    return !["range", "checkbox", "radio", "button", "submit", "reset", "color", "file", "image"].includes(type);
  }

  function send(type, extra) {
    if (ws === null || ws.readyState !== WebSocket.OPEN) return false;
    seq += 1;
    const msg = { type: type, token: config.token, keys: Array.from(held).sort(), seq: seq, t: now() };
    ws.send(JSON.stringify(extra ? Object.assign(msg, extra) : msg));
    return true;
  }

  function releaseAll() {
    held.clear();
    send("keys");
  }

  function onKeyDown(e) {
    const drive = driveCodes.has(e.code);
    if (!drive && !eventCodes.has(e.code)) return;
    // Leave typing in text fields and browser shortcuts (Ctrl/Cmd/Alt + key) alone.
    if (isTextEntry(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
    e.preventDefault();
    e.stopImmediatePropagation();
    let sent = true;
    if (drive) {
      if (!held.has(e.code)) {
        held.add(e.code);
        sent = send("keys"); // a key still held when the bridge connects is sent then
      }
    } else if (!e.repeat) {
      sent = send("event", { code: e.code });
    }
    if (!sent) missedKey(); // not live yet: say so rather than lose the key without a sign
  }

  function missedKey() {
    missed += 1;
    if (config.showBadge && badge !== null && role !== "driver" && role !== "watcher") {
      badge.textContent = "keys: not live yet — wait for “keys: driving”, then press again";
      badge.dataset.missed = String(missed);
    }
  }

  function onKeyUp(e) {
    if (e.code === "MetaLeft" || e.code === "MetaRight") {
      // macOS drops the keyups of keys released while Cmd is held.
      if (held.size > 0) releaseAll();
      return;
    }
    if (!driveCodes.has(e.code) && !eventCodes.has(e.code)) return;
    if (held.delete(e.code)) send("keys");
    if (!isTextEntry(e.target)) {
      e.preventDefault();
      e.stopImmediatePropagation();
    }
  }

  function onWindowBlur(e) {
    // Capture-phase listeners on window also see every element's blur (focus moving from a button to the
    // canvas); only the window itself losing focus releases the keys.
    if (e.target === window) releaseAll();
  }

  function onVisibility() {
    if (document.visibilityState === "hidden") releaseAll();
  }

  const BADGE_TEXT = {
    connecting: "keys: connecting…",
    driver: "keys: driving",
    watcher: "keys: watching (another tab drives)",
    disconnected: "keys: disconnected — reconnecting…",
    rejected: "keys: rejected by the server — reload the page",
  };

  function setRole(next) {
    role = next;
    if (!config.showBadge) return;
    if (badge === null) {
      badge = document.createElement("div");
      badge.id = "demo-rl-keys-badge";
      badge.style.cssText =
        "position:fixed;left:72px;bottom:8px;z-index:100000;pointer-events:none;padding:2px 8px;" +
        "border-radius:4px;font:12px/1.6 system-ui,sans-serif;color:#fff;opacity:0.85";
      document.body.appendChild(badge);
    }
    badge.textContent = BADGE_TEXT[next] || "keys: " + next;
    badge.dataset.role = next;
    badge.style.background = next === "driver" ? "#2f9e44" : next === "watcher" ? "#1971c2" : "#868e96";
  }

  function connect() {
    retryTimer = null;
    if (disposed) return;
    const sock = new WebSocket(url);
    ws = sock;
    sock.onopen = () => {
      retryMs = 100;
      send("keys");
    };
    sock.onmessage = (ev) => {
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch (_err) {
        return;
      }
      if (msg && msg.type === "role") setRole(msg.role);
    };
    sock.onclose = (ev) => {
      if (ws === sock) ws = null;
      if (disposed) return;
      if (NO_RECONNECT.has(ev.code)) {
        setRole("rejected");
        return;
      }
      setRole("disconnected");
      retryTimer = setTimeout(connect, retryMs);
      retryMs = Math.min(2000, retryMs * 2);
    };
  }

  const listeners = [
    [window, "keydown", onKeyDown, true],
    [window, "keyup", onKeyUp, true],
    [window, "blur", onWindowBlur, true],
    [window, "pagehide", releaseAll, true],
    [window, "beforeunload", releaseAll, true],
    [document, "visibilitychange", onVisibility, true],
  ];
  for (const [target, type, fn, capture] of listeners) target.addEventListener(type, fn, capture);
  const heartbeat = setInterval(() => send("heartbeat"), config.heartbeatMs);

  function dispose() {
    if (disposed) return;
    disposed = true;
    for (const [target, type, fn, capture] of listeners) target.removeEventListener(type, fn, capture);
    clearInterval(heartbeat);
    if (retryTimer !== null) clearTimeout(retryTimer);
    held.clear();
    if (ws !== null) {
      send("keys");
      ws.close(1000, "disposed");
      ws = null;
    }
    if (badge !== null) badge.remove();
    if (root.__demoRlKeys === api) delete root.__demoRlKeys;
  }

  const api = {
    dispose: dispose,
    state: () => ({
      token: config.token,
      role: role,
      held: Array.from(held).sort(),
      connected: ws !== null && ws.readyState === WebSocket.OPEN,
      seq: seq,
      missed: missed,
    }),
  };
  root.__demoRlKeys = api;
  setRole("connecting");
  // Connect once the page renders again (two animation frames): viser builds the scene just before this
  // script runs, and with software WebGL that blocks the page for seconds, so a socket opened now would have its
  // first frame (the token) sent only after the bridge's 5 s wait and be closed. A hidden tab renders no frames:
  // the timeout connects it anyway.
  let started = false;
  const start = () => {
    if (started || disposed) return;
    started = true;
    clearTimeout(startTimer);
    connect();
  };
  const startTimer = setTimeout(start, 1500);
  requestAnimationFrame(() => requestAnimationFrame(start));
  if (root.__demoRlLoading && typeof root.__demoRlLoading.arrived === "function") root.__demoRlLoading.arrived();
  return api;
}
