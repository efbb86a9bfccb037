// The hsi console page: one websocket; JSON snapshots (state), the robots' camera frames (JSON,
// {"type": "cameras"}) and the operator's binary JPEG frames arrive; buttons send
// {"type": "stop"|"resume"|"pause"|"play"|"speed"|"seek"}, a chosen robot {"type": "watch"}. No libraries.
"use strict";
const $ = (id) => document.getElementById(id);
let ws = null, last = null, frameUrl = null, seeking = false;

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "blob";
  ws.onopen = () => { $("link").textContent = "live"; $("link").className = "badge up"; };
  ws.onclose = () => { $("link").textContent = "disconnected"; $("link").className = "badge gone"; setTimeout(connect, 250); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      const msg = JSON.parse(ev.data);
      if (msg.type === "cameras") renderCameras(msg.frames);
      else { last = msg; render(last); }
    }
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
  renderGrammar(s);
  renderPerception(s);
  renderGestures(s.gestures, s.gesture_count);
  renderCounters(s);
  renderMetrics(s.metrics);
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
    if (r.another_grammar) { tr.className = "another"; tr.title = `runs another grammar (${st.grammar || "none said"}) than the swarm's`; }
    tr.onclick = () => watch(r.id);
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

function renderMetrics(m) {
  const v = (x, digits, unit) => (m && x !== null && x !== undefined ? fmt(x, digits) + unit : "–");
  $("m-spread").textContent = v(m && m.spread_m, 3, " m");
  $("m-speed").textContent = v(m && m.centroid_speed_mps, 3, " m/s");
  $("m-polarization").textContent = v(m && m.polarization, 3, "");
  $("m-error").textContent = v(m && m.formation_error_m, 3, " m");
  const r = m && m.response;
  $("m-response").textContent = !r ? "–" : `${r.gesture} (${r.robots} robots): ` + (r.response_s === null ? "not yet" : fmt(r.response_s, 2) + " s");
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
  if (!e) { $("votes").textContent = "filter: no view from the operator yet"; $("eyes-reason").hidden = true; drawHand(null); return; }
  const probs = e.probs || {};
  const top = Object.keys(probs).length ? Object.entries(probs).sort((a, b) => b[1] - a[1])[0][0] : null;
  for (const [g, p] of Object.entries(probs)) {  // (in the classifier's order, as the eyes sent them)
    const pct = Math.round(100 * p);
    box.insertAdjacentHTML("beforeend", `<div class="bar${g === top ? " top" : ""}"><span>${g}</span>` +
      `<div class="track"><div class="fill" style="width:${pct}%"></div></div><span>${pct}%</span></div>`);
  }
  if (!Object.keys(probs).length) box.innerHTML = '<p class="note">label eyes: no probabilities</p>';
  $("votes").textContent = `frame: ${e.predicted}` + (e.shown ? ` (hand shows ${e.shown})` : "") +
    ` · filter: ${e.candidate} has ${e.votes} of the last ${e.window} frames (an event needs ${e.needed})` +
    ` · held: ${e.held}`;
  renderReason(e);
  drawHand(e);
}

// -- what the eyes made of the frame: why it gave no command, the hand the landmarks found -----
const WHY = {  // reason -> [kind, what the operator reads] (hsi.messages.EyesView.reason)
  no_hand: ["none", "no command: no hand in view"],
  low_presence: ["none", "no command: the hand is too unclear to read"],
  unknown_shape: ["none", "no command: a hand shape that is none of our gestures"],
  two_blobs: ["none", "no command: two shapes in view (two hands, or a hand and a face)"],
  uncertain: ["abstain", "unsure: a hand, but no gesture stands out (this frame votes for nothing)"],
  ambiguous: ["abstain", "unsure: a hand between two gestures (this frame votes for nothing)"],
};
// MediaPipe's hand: 0 the wrist, then four points per finger from its base to its tip
const BONES = [[0, 1], [1, 2], [2, 3], [3, 4], [0, 5], [5, 6], [6, 7], [7, 8], [5, 9], [9, 10], [10, 11], [11, 12],
  [9, 13], [13, 14], [14, 15], [15, 16], [13, 17], [17, 18], [18, 19], [19, 20], [0, 17]];
const reasonsShown = [];  // each reason the page has said, in order of first showing (read by the tests)
window.hsiReasons = reasonsShown;

function renderReason(e) {
  const el = $("eyes-reason");
  if (!e.recognizer) { el.hidden = true; return; }  // label eyes see no frames
  const key = e.reason || (e.predicted === "None" ? "model_none" : "command");
  const [kind, text] = e.reason ? (WHY[e.reason] || ["none", `no command: ${e.reason}`])
    : e.predicted === "None" ? ["none", "no command: the model sees no gesture"] : ["command", `this frame shows ${e.predicted}`];
  el.className = `reason ${kind}`; el.textContent = text; el.dataset.reason = key; el.hidden = false;
  if (!reasonsShown.includes(key)) reasonsShown.push(key);
  $("frame-note").textContent = e.recognizer === "landmarks"
    ? "the frame, the 21 landmarks found (green) and the box they were read in (yellow" + (e.hand && e.hand.tracked ? ", followed from the frame before)" : ")")
    : "frame | silhouette";
}

function drawHand(e) {
  const img = $("frame"), cv = $("frame-hand");
  $("frame-box").classList.toggle("landmarks", !!(e && e.recognizer === "landmarks"));
  const hand = e && e.hand;
  if (!hand || img.hidden || !img.clientWidth) { cv.hidden = true; cv.dataset.points = "0"; return; }
  const w = img.clientWidth, h = img.clientHeight;
  if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; }
  const ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, w, h);
  const at = ([x, y]) => [x * w, y * h];
  ctx.setLineDash([6, 4]); ctx.strokeStyle = "#ffd400"; ctx.lineWidth = 2;
  ctx.beginPath();
  hand.box.forEach((c, i) => { const [x, y] = at(c); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
  ctx.closePath(); ctx.stroke(); ctx.setLineDash([]);
  ctx.strokeStyle = "#2ee86a"; ctx.lineWidth = 2.5;
  for (const [a, b] of BONES) {
    const [xa, ya] = at(hand.points[a]), [xb, yb] = at(hand.points[b]);
    ctx.beginPath(); ctx.moveTo(xa, ya); ctx.lineTo(xb, yb); ctx.stroke();
  }
  ctx.fillStyle = "#ff3b30"; ctx.strokeStyle = "#fff"; ctx.lineWidth = 1;
  for (const p of hand.points) { const [x, y] = at(p); ctx.beginPath(); ctx.arc(x, y, 3, 0, 2 * Math.PI); ctx.fill(); ctx.stroke(); }
  cv.hidden = false;
  cv.dataset.points = String(hand.points.length);
  document.body.dataset.handsDrawn = String(Number(document.body.dataset.handsDrawn || 0) + 1);
}
$("frame").onload = () => drawHand(last && last.eyes);  // (a new frame, or a new size: the hand over it again)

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
  const g = m.goal;  // a goal region (x: [x0, x1], y: [y0, y1]), else the goal line x = goal_x
  ctx.strokeStyle = "#2e6bbf";
  if (g) ctx.strokeRect(X(g.x[0]), Y(g.y[1]), (g.x[1] - g.x[0]) * k, (g.y[1] - g.y[0]) * k);
  else { ctx.beginPath(); ctx.moveTo(X(m.goal_x), Y(0)); ctx.lineTo(X(m.goal_x), Y(m.width)); ctx.stroke(); }
  ctx.strokeStyle = "#aaa"; ctx.beginPath(); ctx.moveTo(X(m.start_x), Y(0)); ctx.lineTo(X(m.start_x), Y(m.width)); ctx.stroke();
  ctx.setLineDash([]);
  ctx.fillStyle = "#2e6bbf"; ctx.font = "12px sans-serif";
  if (g) ctx.fillText("goal", X(g.x[0]) + 3, Y(g.y[1]) + 12); else ctx.fillText("goal", X(m.goal_x) + 3, Y(m.width) + 12);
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
    if (r.perception_odd || r.another_grammar) {  // a red ring around it, apart from its disc (a stopped robot is red too)
      ctx.strokeStyle = "#d11f1f"; ctx.lineWidth = 3; ctx.beginPath(); ctx.arc(X(x), Y(y), rad + 6, 0, 2 * Math.PI); ctx.stroke();
    }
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
// -- the grammar: its rules, robots of another one, what an armed robot can still complete ---
function renderGrammar(s) {
  const g = s.grammar;
  if (!g) return;
  const short = (d) => (d ? d.slice(0, 12) : "–");
  $("grammar-id").textContent = g.given ? `(${g.name ? g.name + ", " : ""}digest ${short(g.digest)}; stop ${g.stop}, resume ${g.resume}, ` +
    `a sequence begun waits ${fmt(g.arm_timeout_s, 1)} s)` : g.digest ? `(digest ${short(g.digest)}, most robots'; start the console with --grammar FILE for its rules)` :
    s.robots.length ? "(no majority: the robots run different grammars)" : "(waiting for the robots)";
  const open = new Set();
  for (const r of s.robots) for (const o of r.open || []) open.add(o.sequence.join(" "));
  const body = $("grammar-rules").querySelector("tbody");
  body.innerHTML = "";
  $("grammar-rules").hidden = !g.rules;
  for (const rule of g.rules || []) {
    const tr = document.createElement("tr");
    const seq = rule.sequence.join(" ");
    if (open.has(seq)) tr.className = "open";
    const args = Object.entries(rule.args).map(([k, v]) => `${k} ${v}`).join(", ");
    tr.innerHTML = `<td>${rule.sequence.map(gest).join(" ")}</td><td>${esc(rule.behaviour)}${args ? ` <span class="muted">(${esc(args)})</span>` : ""}</td>` +
      `<td>${rule.when === "always" ? "also moving" : "stopped"}</td>`;
    body.appendChild(tr);
  }
  const another = g.another;
  $("grammar-legend").hidden = !another.length;
  $("grammar-note").className = "note" + (another.length ? " odd" : "");
  $("grammar-note").textContent = another.length ?
    `robot ${another.join(", ")} run${another.length === 1 ? "s" : ""} another grammar (${another.map((i) => short((s.robots.find((r) => r.id === i).state || {}).grammar)).join(", ")}): highlighted red` :
    s.robots.length && g.digest ? "every robot runs this grammar" : "";
  const armed = s.robots.filter((r) => r.open);
  $("grammar-open").innerHTML = armed.map((r) => `<p class="note" data-robot="${r.id}">robot ${r.id} has shown ${r.state.armed.map(gest).join(" ")}: ` +
    (r.open.length ? "can still complete " + r.open.map((o) => `${o.sequence.map(gest).join(" ")} <span class="muted">(${esc(o.behaviour)}; next ${o.next.map(esc).join(" ")})</span>`).join(", ")
                   : "nothing can complete") + "</p>").join("");
}

// -- onboard perception: what each robot saw and decided, and its own camera ------------------
const esc = (t) => String(t).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));
const gest = (g) => (g ? `<span class="g">${esc(g)}</span>` : '<span class="muted">–</span>');
let watched = null;  // the robot whose camera this page watches (a big swarm), or null
const frames = {};   // robot -> its newest camera frame here

function onboard(s) { return s.robots.some((r) => r.perception && r.perception.mode === "onboard"); }

function why(r, s) {
  const p = r.perception, m = s.sequences.majority;
  const out = [];
  if (p.sequence_differs) out.push(p.differs_at.length ? `applied another command than most robots at #${p.differs_at.join(", #")}`
                                                        : `its sequence differs from the majority's (${m.decided} commands)`);
  if (p.lags) out.push(`lags: ${p.decided ?? 0} of ${m.decided} commands, ${fmt(p.lag_s, 1)} s behind`);
  return out.join("; ");
}

function renderPerception(s) {
  const label = $("perception");
  label.hidden = s.perception === null;
  if (s.perception !== null) {
    label.className = "badge " + s.perception;
    label.textContent = `perception: ${s.perception}` + (s.perception === "onboard" && s.hand ? ` · hand shows ${s.hand.gesture === "None" ? "nothing" : s.hand.gesture}` : "");
  }
  const on = onboard(s);
  $("perception-panel").hidden = !on; $("odd-legend").hidden = !on;
  $("cameras-panel").hidden = !(s.cameras && s.cameras.robots.length);
  $("operator-eyes").hidden = on && !s.eyes;  // onboard: nobody recognises for the swarm
  if (!on) return;
  const body = $("seen").querySelector("tbody");
  body.innerHTML = "";
  const m = s.sequences.majority;
  for (const r of s.robots) {
    const p = r.perception;
    if (!p) continue;
    const tr = document.createElement("tr");
    tr.dataset.robot = r.id;
    tr.className = (r.perception_odd ? "odd" : "") + (watched === r.id ? " watched" : "");
    if (r.perception_odd) tr.title = why(r, s);
    const said = p.said ? gest(p.said.gesture) + (p.said_differs ? ' <span class="muted">(≠ its camera)</span>' : "") : gest(null);
    const behind = m.decided !== null && p.decided !== null && p.decided < m.decided ? ` <span class="muted">of ${m.decided}</span>` : "";
    const lag = p.lag_s !== null && p.lag_s > 0 ? ` <span class="muted">(${fmt(p.lag_s, 1)} s behind)</span>` : "";
    const d = p.last;
    const voters = d && d.voter_count ? `, seen by ${d.voters.join(",")}${d.voter_count > d.voters.length ? "…" : ""}` : "";
    const last = d ? `${gest(d.gesture)} <span class="muted">#${d.height}${d.round ? `, round ${d.round}` : ""}${voters}</span>` : gest(null);
    tr.innerHTML = `<td>${r.id}</td><td>${gest(p.sees)}</td><td>${said}</td><td>${p.decided ?? "–"}${behind}${lag}</td>` +
      `<td>${last}</td><td><code>${esc((p.sequence || "–").slice(0, 8))}</code></td><td>${esc(p.faulty || "")}</td>`;
    tr.onclick = () => watch(r.id);
    body.appendChild(tr);
  }
  const odd = s.robots.filter((r) => r.perception_odd);
  $("sequences").textContent = odd.length ? odd.map((r) => `robot ${r.id}: ${why(r, s)}`).join(" · ") + " (highlighted red)" :
    s.sequences.agree && m.decided !== null ? `every robot holds the same sequence: ${m.decided} commands (digest ${(m.sequence || "–").slice(0, 8)})` :
    "the robots are applying a decision";
  renderCameraTiles(s);
}

function watch(robot) {
  if (!last || !last.cameras || !last.cameras.robots.includes(robot)) return;
  watched = robot;
  $("camera-pick").value = String(robot);
  send({ type: "watch", robot });
  if (!last.cameras.thumbnails) { $("cameras").innerHTML = ""; renderCameraTiles(last); }
}
$("camera-pick").onchange = () => watch(Number($("camera-pick").value));

function tile(robot) {
  let fig = $("cameras").querySelector(`figure[data-robot="${robot}"]`);
  if (!fig) {
    fig = document.createElement("figure");
    fig.className = "cam"; fig.dataset.robot = robot;
    fig.innerHTML = '<div class="nohand">no frame yet</div><figcaption></figcaption>';
    fig.onclick = () => watch(robot);
    $("cameras").appendChild(fig);
  }
  return fig;
}

function renderCameraTiles(s) {
  const c = s.cameras;
  if (!c || !c.robots.length) return;
  $("camera-rate").textContent = `(≤ ${c.hz} frames/s each)`;
  $("camera-pick-label").hidden = c.thumbnails;
  if (!c.thumbnails && $("camera-pick").options.length !== c.robots.length) {
    $("camera-pick").innerHTML = c.robots.map((r) => `<option value="${r}">${r}</option>`).join("");
    $("camera-pick").value = String(watched ?? c.robots[0]);
  }
  const shown = c.thumbnails ? c.robots : [watched ?? c.robots[0]];
  $("cameras").classList.toggle("one", !c.thumbnails);
  for (const fig of [...$("cameras").querySelectorAll("figure")]) if (!shown.includes(Number(fig.dataset.robot))) fig.remove();
  const byId = Object.fromEntries(s.robots.map((r) => [r.id, r]));
  for (const robot of shown) {
    const fig = tile(robot), r = byId[robot], p = r && r.perception;
    fig.classList.toggle("odd", Boolean(r && r.perception_odd));
    fig.querySelector("figcaption").textContent = `robot ${robot}` + (p ? ` · saw ${p.sees || "–"} · applied ${p.decided ?? "–"}` : "");
    if (frames[robot]) showFrame(fig, frames[robot]);
  }
}

function showFrame(fig, f) {
  const old = fig.querySelector("img, .nohand");
  if (f.jpeg) {
    let img = fig.querySelector("img");
    if (!img) { img = document.createElement("img"); img.alt = `robot ${f.robot}'s camera`; old.replaceWith(img); }
    img.src = "data:image/jpeg;base64," + f.jpeg;
  } else {
    let box = fig.querySelector(".nohand");
    if (!box) { box = document.createElement("div"); box.className = "nohand"; old.replaceWith(box); }
    box.textContent = `no hand in sight${f.seen ? ` (${f.seen})` : ""}`;
  }
  fig.dataset.t = String(f.t);
}

function renderCameras(list) {
  document.body.dataset.cameraFrames = String(Number(document.body.dataset.cameraFrames || 0) + list.length);
  if (!document.body.dataset.cameraFirst) document.body.dataset.cameraFirst = String(Date.now());  // (read by the tests)
  for (const f of list) {
    frames[f.robot] = f;
    const fig = $("cameras").querySelector(`figure[data-robot="${f.robot}"]`);
    if (fig) showFrame(fig, f);
  }
}
connect();
