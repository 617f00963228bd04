// demo-rl recording page: a "loading the maze" notice shown from the page's first messages until the 3D scene
// has been drawn.
//
// viser draws nothing in the 3D view until it has built the scene (several seconds with software WebGL), so
// without this the page is blank and gives no sign that anything is coming. demo_rl/record/page.py sends this
// file once, as a broadcast RunJavascriptMessage, before the recorder draws the scene: viser replays it to
// every tab ahead of the scene's messages. The key-capture script (keys.js), which each tab gets after the
// scene, calls window.__demoRlLoading.arrived(); the notice goes two animation frames later (the maze has been
// drawn once). It also goes after GIVE_UP_MS. A key pressed while it shows changes its second line: keys are not
// live until the badge says "keys: driving".

(function installDemoRlLoading() {
  "use strict";
  const GIVE_UP_MS = 60000;
  if (window.__demoRlLoading) return;

  const style = document.createElement("style");
  style.textContent =
    "@keyframes demoRlSpin{to{transform:rotate(360deg)}}" +
    "#demo-rl-loading{position:fixed;inset:0;z-index:99999;display:flex;align-items:center;" +
    "justify-content:center;pointer-events:none;transition:opacity .3s}" +
    "#demo-rl-loading>div{display:flex;gap:14px;align-items:center;padding:16px 24px;border-radius:8px;" +
    "background:rgba(255,255,255,.95);box-shadow:0 2px 14px rgba(0,0,0,.18);" +
    "font:15px/1.45 system-ui,sans-serif;color:#222}" +
    "#demo-rl-loading .spin{width:24px;height:24px;border-radius:50%;border:3px solid #ddd;" +
    "border-top-color:#e8590c;animation:demoRlSpin .9s linear infinite}" +
    "#demo-rl-loading small{color:#666;font-size:13px}";
  const el = document.createElement("div");
  el.id = "demo-rl-loading";
  el.setAttribute("role", "status");
  el.innerHTML =
    '<div><div class="spin"></div><div><b>Loading the maze…</b><br>' +
    "<small>the 3D view appears in a few seconds</small></div></div>";

  function mount() {
    document.head.appendChild(style);
    document.body.appendChild(el);
  }
  if (document.body) mount();
  else document.addEventListener("DOMContentLoaded", mount);

  let done = false;
  function remove() {
    if (done) return;
    done = true;
    el.style.opacity = "0";
    setTimeout(() => {
      el.remove();
      style.remove();
    }, 350);
    window.__demoRlLoading.removedAt = performance.now();
    window.removeEventListener("keydown", onEarlyKey, true);
  }

  function arrived() {
    // keys.js comes after the scene's messages: two animation frames later the maze has been drawn once.
    requestAnimationFrame(() => requestAnimationFrame(remove));
  }

  // A key pressed while the maze loads goes nowhere yet (keys.js is not installed): say so in the notice.
  function onEarlyKey(e) {
    if (done || e.ctrlKey || e.metaKey || e.altKey || window.__demoRlKeys) return;
    window.__demoRlLoading.earlyKeys += 1;
    const small = el.querySelector("small");
    if (small) small.textContent = "keys are not live yet: drive once “keys: driving” shows at the bottom left";
  }
  window.addEventListener("keydown", onEarlyKey, true);

  const giveUp = setTimeout(remove, GIVE_UP_MS);
  window.__demoRlLoading = {
    shownAt: performance.now(),
    removedAt: null,
    earlyKeys: 0,
    arrived: arrived,
    remove: () => {
      clearTimeout(giveUp);
      remove();
    },
  };
})();
