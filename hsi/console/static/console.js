// The hsi console page: one websocket; JSON snapshots (state) and binary JPEG frames arrive,
// buttons send {"type": "stop"|"resume"|"pause"|"play"|"speed"|"seek"}. No libraries.
"use strict";
const $ = (id) => document.getElementById(id);
const GESTURES = ["C", "Fist", "L", "Ok", "Palm", "Peace", "None"];
let ws = null, last = null, frameUrl = null, seeking = false;

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "blob";
  ws.onopen = () => { $("link").textContent = "live"; $("link").className = "badge up"; };
  ws.onclose = () => { $("link").textContent = "disconnected"; $("link").className = "badge gone"; setTimeout(connect, 250); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") { last = JSON.parse(ev.data); render(last); }
    else {
      if (frameUrl) URL.revokeObjectURL(frameUrl);
      frameUrl = URL.createObjectURL(ev.data);
      $("frame").src = frameUrl;
      $("frame").hidden = false; $("no-frame").hidden = true; $("frame-note").hidden = false;
      document.body.dataset.frames = String(Number(document.body.dataset.frames || 0) + 1);
    }
  };
}
function send(obj) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(obj)); }
$("stop").onclick = () => send({ type: "stop" });
$("resume").onclick = () => send({ type: "resume" });
$("play").onclick = () => send({ type: last && last.replay && last.replay.paused ? "play" : "pause" });
$("speed").onchange = () => send({ type: "speed", value: Number($("speed").value) });
$("seek").oninput = () => { seeking = true; };
$("seek").onchange = () => { seeking = false; send({ type: "seek", t: Number($("seek").value) }); };

const fmt = (v, d = 2) => (v === null || v === undefined ? "–" : Number(v).toFixed(d));

const seen = [];  // each distinct (modes, plan's Palm seen) the page has shown, in order (read by the tests)
window.hsiSeen = seen;

function render(s) {
  document.body.dataset.states = String(Number(document.body.dataset.states || 0) + 1);
  const modes = s.robots.map((r) => (r.state ? r.state.mode : "unknown"));
  const palm = s.gestures.some((g) => g.gesture === "Palm" && !g.source.startsWith("console"));
  const entry = JSON.stringify({ modes, palm });
  if (!seen.length || seen[seen.length - 1].key !== entry) seen.push({ key: entry, modes, palm });
  $("world").textContent = "world: " + (s.map ? `${s.map.name} (${s.map.robots} robots)` : "waiting for the world…");
  $("clock").textContent = s.t === null ? "t = –" : `t = ${fmt(s.status ? s.status.sim_time_s : s.t, 1)} s`;
  $("stop").disabled = !s.live; $("resume").disabled = !s.live;
  renderReplay(s.replay);
  renderRobots(s);
  renderGestures(s.gestures, s.gesture_count);
  renderCounters(s);
  renderPresence(s.presence);
  renderEyes(s.eyes);
  drawMap(s);
}

function renderReplay(r) {
  $("replay").hidden = !r;
  if (!r) return;
  $("link").textContent = "replay"; $("link").className = "badge gone";
  $("play").textContent = r.paused ? "Play" : r.done ? "At the end" : "Pause";
  if (document.activeElement !== $("speed")) {
    const want = String(r.speed);
    if (![...$("speed").options].some((o) => o.value === want)) $("speed").add(new Option(want, want));
    $("speed").value = want;
  }
  $("seek").min = r.start; $("seek").max = r.end;
  if (!seeking) $("seek").value = r.t;
  $("replay-pos").textContent = `${fmt(r.t - r.start, 1)} / ${fmt(r.end - r.start, 1)} s at ${r.speed}×`;
}

function renderRobots(s) {
  const body = $("robots").querySelector("tbody");
  body.innerHTML = "";
  for (const r of s.robots) {
    const st = r.state || {};
    const mode = st.mode || "unknown";
    const tr = document.createElement("tr");
    tr.dataset.robot = r.id; tr.dataset.mode = mode;
    if (r.disagrees) tr.className = "disagrees";
    const armed = mode === "armed" && r.armed_left_s !== null ? ` (${fmt(r.armed_left_s, 1)} s left)` : "";
    const wp = st.target ? `#${st.waypoint} (${fmt(st.target[0])}, ${fmt(st.target[1])})` : (st.waypoint ?? "–");
    tr.innerHTML = `<td>${r.id}</td><td><span class="mode mode-${mode}">${mode}</span>${armed}</td>` +
      `<td>${st.cohesion_step ?? "–"}</td><td>${st.spacing !== undefined ? fmt(st.spacing) + " m" : "–"}</td>` +
      `<td>${wp}</td><td>${st.cause ?? "–"}</td>` +
      `<td class="safety">${st.interventions ?? "–"}${st.interventions ? ` (${fmt(st.intervention_dv, 2)} m/s)` : ""}</td>`;
    body.appendChild(tr);
  }
  const changed = s.robots.reduce((n, r) => n + ((r.state && r.state.interventions) || 0), 0);
  $("interventions").textContent = s.robots.length ? `${changed} commands changed` : "–";
  const odd = s.robots.filter((r) => r.disagrees).map((r) => r.id);
  $("agreement").textContent = s.robots.length < 2 ? "" :
    odd.length ? `robot ${odd.join(", ")} disagree${odd.length === 1 ? "s" : ""} with the others (highlighted)` : "all robots agree";
}

const firstShown = {};  // "source/seq" -> Date.now() when the page first showed it (read by the benchmark)
window.hsiFirstShown = firstShown;

function renderGestures(list, count) {
  const now = Date.now();
  for (const g of list) { const k = `${g.source}/${g.seq}`; if (!(k in firstShown)) firstShown[k] = { t: g.t, shown: now }; }
  const box = $("gestures");
  box.innerHTML = "";
  if (!list.length) { box.innerHTML = '<span class="note">none yet</span>'; return; }
  if (count > list.length) box.insertAdjacentHTML("beforeend", `<span class="note">… ${count - list.length} earlier</span>`);
  for (const g of list) {
    const c = document.createElement("span");
    c.className = "chip" + (g.source.startsWith("console") ? " console" : "");
    c.textContent = g.gesture; c.title = `${g.source} at t=${fmt(g.t)} s, confidence ${g.confidence}`;
    box.appendChild(c);
  }
}

function renderCounters(s) {
  const st = s.status;
  $("collisions").textContent = st ? `${st.collisions} (wall ${st.robot_wall}, robot ${st.robot_robot}, boundary ${st.boundary})` : "–";
  $("clearance").textContent = st && st.min_clearance !== null ? fmt(st.min_clearance, 3) + " m" : "–";
  $("dropped").textContent = s.dropped + (s.console && s.console.dropped_by_browsers ? ` (+${s.console.dropped_by_browsers} by slow browsers)` : "");
  $("reached").textContent = st ? `${st.reached.filter(Boolean).length} / ${st.reached.length}` + (st.final ? " — run ended" : "") : "–";
}

function renderPresence(p) {
  const box = $("presence");
  box.innerHTML = "";
  const roles = Object.keys(p);
  for (const want of ["world", "operator", "tracker"]) if (!roles.includes(want)) roles.push(want);
  roles.sort((a, b) => a.localeCompare(b, undefined, { numeric: true }));
  for (const role of roles) {
    const c = document.createElement("span");
    const up = p[role] === true;
    c.className = "badge " + (up ? "up" : "gone");
    c.textContent = `${role}: ${up ? "up" : role in p ? "gone" : "not seen"}`;
    c.dataset.role = role;
    box.appendChild(c);
  }
}

function renderEyes(e) {
  const box = $("probs");
  box.innerHTML = "";
  if (!e) { $("votes").textContent = "filter: no view from the operator yet"; return; }
  const probs = e.probs || {};
  const top = Object.keys(probs).length ? Object.entries(probs).sort((a, b) => b[1] - a[1])[0][0] : null;
  for (const g of GESTURES) {
    if (!(g in probs)) continue;
    const pct = Math.round(100 * probs[g]);
    box.insertAdjacentHTML("beforeend", `<div class="bar${g === top ? " top" : ""}"><span>${g}</span>` +
      `<div class="track"><div class="fill" style="width:${pct}%"></div></div><span>${pct}%</span></div>`);
  }
  if (!Object.keys(probs).length) box.innerHTML = '<p class="note">label eyes: no probabilities</p>';
  $("votes").textContent = `frame: ${e.predicted}` + (e.shown ? ` (hand shows ${e.shown})` : "") +
    ` · filter: ${e.candidate} has ${e.votes} of the last ${e.window} frames (an event needs ${e.needed})` +
    ` · held: ${e.held}`;
}

function drawMap(s) {
  const cv = $("map"), ctx = cv.getContext("2d");
  const m = s.map;
  if (!m) { ctx.clearRect(0, 0, cv.width, cv.height); ctx.fillText("waiting for the world's map…", 20, 30); return; }
  const pad = 10, W = cv.width - 2 * pad;
  const k = W / Math.max(m.length, m.width);
  const H = Math.round(m.width * k) + 2 * pad;
  if (cv.height !== H) cv.height = H;
  const X = (x) => pad + x * k, Y = (y) => pad + (m.width - y) * k;
  ctx.clearRect(0, 0, cv.width, cv.height);
  ctx.strokeStyle = "#333"; ctx.lineWidth = 2; ctx.strokeRect(X(0), Y(m.width), m.length * k, m.width * k);
  ctx.fillStyle = "#555";
  for (const [x0, y0, x1, y1] of m.walls) ctx.fillRect(X(x0), Y(y1), (x1 - x0) * k, (y1 - y0) * k);
  ctx.setLineDash([6, 4]); ctx.lineWidth = 1.5;
  ctx.strokeStyle = "#2e6bbf"; ctx.beginPath(); ctx.moveTo(X(m.goal_x), Y(0)); ctx.lineTo(X(m.goal_x), Y(m.width)); ctx.stroke();
  ctx.strokeStyle = "#aaa"; ctx.beginPath(); ctx.moveTo(X(m.start_x), Y(0)); ctx.lineTo(X(m.start_x), Y(m.width)); ctx.stroke();
  ctx.setLineDash([]);
  ctx.fillStyle = "#2e6bbf"; ctx.font = "12px sans-serif"; ctx.fillText("goal", X(m.goal_x) + 3, Y(m.width) + 12);
  const colours = { stopped: "#c0392b", armed: "#d68910", moving: "#2f8f46", done: "#2e6bbf", stale: "#7f8c8d" };
  let drawn = 0;
  for (const r of s.robots) {
    if (!r.pose) continue;
    drawn++;
    const colour = colours[r.state && r.state.mode] || "#889";
    if (r.trail.length > 1) {
      ctx.strokeStyle = colour; ctx.globalAlpha = 0.45; ctx.lineWidth = 1.5; ctx.beginPath();
      r.trail.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
      ctx.stroke(); ctx.globalAlpha = 1;
    }
    // the waypoint (as of the robot's last change of state: progress along the path is not
    // published): a dashed line to a small ring, only while it is still ahead (robots go +x)
    if (r.state && r.state.target && r.state.mode !== "done" && r.state.target[0] >= r.pose[0] - 0.05) {
      const [tx, ty] = r.state.target;
      ctx.strokeStyle = colour; ctx.lineWidth = 1; ctx.setLineDash([3, 3]); ctx.beginPath();
      ctx.moveTo(X(r.pose[0]), Y(r.pose[1])); ctx.lineTo(X(tx), Y(ty)); ctx.stroke(); ctx.setLineDash([]);
      ctx.lineWidth = 1.5; ctx.beginPath(); ctx.arc(X(tx), Y(ty), 4, 0, 2 * Math.PI); ctx.stroke();
    }
    const [x, y, th] = r.pose, rad = Math.max(3, m.radius * k);
    ctx.fillStyle = colour; ctx.strokeStyle = r.disagrees ? "#ff8c00" : "#222"; ctx.lineWidth = r.disagrees ? 4 : 1.5;
    ctx.beginPath(); ctx.arc(X(x), Y(y), rad, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(X(x), Y(y));
    ctx.lineTo(X(x + Math.cos(th) * m.radius), Y(y + Math.sin(th) * m.radius)); ctx.stroke();
    if (s.robots.length <= 30) { ctx.fillStyle = "#000"; ctx.fillText(String(r.id), X(x) + rad + 2, Y(y) - rad); }
  }
  ctx.strokeStyle = "#e00000"; ctx.lineWidth = 2;
  for (const c of s.collisions) {
    ctx.beginPath(); ctx.moveTo(X(c.x) - 6, Y(c.y) - 6); ctx.lineTo(X(c.x) + 6, Y(c.y) + 6);
    ctx.moveTo(X(c.x) + 6, Y(c.y) - 6); ctx.lineTo(X(c.x) - 6, Y(c.y) + 6); ctx.stroke();
  }
  cv.dataset.robots = String(drawn);
}
connect();
