// humanfollow live page: polls the viewer's JSON and JPEG, draws on canvases. Written for this
// project (Apache-2.0, like the rest of it), no libraries, no build step.
"use strict";
const PL_COLORS = ["#2ecc40", "#ffa500", "#ff3b30"];
const STATE_PERIOD_MS = 50, ROUTES_PERIOD_MS = 1000, TIMEOUT_MS = 1500;  // state: 20 Hz aimed at
const $ = (id) => document.getElementById(id);
let state = null, lastFrameSeq = -1, frameBitmap = null, connected = false, frameInFlight = false;
window.hfStats = { states: 0, frames: 0 };  // updates drawn, for tests and the cost benchmark

async function fetchWithTimeout(url) {
  const abort = new AbortController();
  const timer = setTimeout(() => abort.abort(), TIMEOUT_MS);
  try { return await fetch(url, { signal: abort.signal, cache: "no-store" }); } finally { clearTimeout(timer); }
}

function setConnected(up) {
  connected = up;
  const el = $("conn");
  el.className = "conn " + (up ? "up" : "down");
  el.textContent = up ? "live" : "viewer unreachable — reconnecting…";
  if (!up) document.querySelectorAll("#services tbody tr").forEach((row) => row.dataset.status = "unknown");
}

async function pollState() {
  const started = performance.now();
  try {
    const response = await fetchWithTimeout("state.json");
    if (!response.ok) throw new Error(response.status);
    state = await response.json();
    window.hfStats.states += 1;
    setConnected(true);
    render();
    if (state.frame && state.frame.seq !== lastFrameSeq && !frameInFlight) pollFrame();  // in parallel
  } catch (error) {
    setConnected(false);
  }
  // keeps trying for ever: the page reconnects by itself; the period counts from the start
  setTimeout(pollState, Math.max(0, STATE_PERIOD_MS - (performance.now() - started)));
}

async function pollFrame() {
  frameInFlight = true;
  try {
    const response = await fetchWithTimeout("frame.jpg");
    if (response.status !== 200) { lastFrameSeq = state.frame.seq; return; }
    const seq = Number(response.headers.get("X-Frame-Seq"));
    const bitmap = await createImageBitmap(await response.blob());
    if (frameBitmap) frameBitmap.close();
    frameBitmap = bitmap;
    lastFrameSeq = seq;
    window.hfStats.frames += 1;
    drawCamera();
  } catch (error) {
    /* shown by the state poll */
  } finally {
    frameInFlight = false;
  }
  if (state && state.frame && state.frame.seq !== lastFrameSeq) setTimeout(pollFrame, 0);  // a newer one came
}

async function pollRoutes() {
  try {
    const response = await fetchWithTimeout("routes.json");
    if (response.ok) drawMap(await response.json());
  } catch (error) { /* shown by the state poll */ }
  setTimeout(pollRoutes, ROUTES_PERIOD_MS);
}

function fmt(value, digits) { return value === null || value === undefined ? "–" : Number(value).toFixed(digits); }

function render() {
  drawCamera();
  const track = state.track;
  const pl = $("pl");
  pl.textContent = track ? String(track.pl) : "–";
  pl.dataset.pl = track ? String(track.pl) : "";
  $("psr").textContent = track ? fmt(track.psr, 2) : "–";
  $("psr-aver").textContent = track ? fmt(track.psr_aver, 2) : "–";
  $("depth").textContent = track ? fmt(track.depth_m, 2) : "–";
  $("track-seq").textContent = track ? String(track.seq) : "–";
  $("frame-info").textContent = state.frame ? `frame ${state.frame.seq} · ${state.counts.frames} received` : "no frame yet";
  const command = state.command;
  $("command").textContent = command
    ? `v ${fmt(command.linear, 2)} m/s · ω ${fmt(command.angular, 2)} rad/s · ${command.reason} · ${fmt(command.age_s, 1)} s ago`
    : "no command yet";
  drawPlot(state.indicators);
  drawServices(state.services);
}

function drawCamera() {
  const canvas = $("camera"), ctx = canvas.getContext("2d");
  if (!frameBitmap) { ctx.fillStyle = "#000"; ctx.fillRect(0, 0, canvas.width, canvas.height); return; }
  if (canvas.width !== frameBitmap.width) { canvas.width = frameBitmap.width; canvas.height = frameBitmap.height; }
  ctx.drawImage(frameBitmap, 0, 0);
  const track = state.track;
  if (!track) return;
  const [x, y, w, h] = track.box, color = PL_COLORS[track.pl];
  ctx.lineWidth = 3; ctx.strokeStyle = color; ctx.strokeRect(x, y, w, h);
  ctx.beginPath(); ctx.arc(track.center[0], track.center[1], 6, 0, 2 * Math.PI); ctx.fillStyle = color; ctx.fill();
  ctx.font = "bold 16px system-ui"; ctx.fillText(`PL ${track.pl}`, x, Math.max(16, y - 6));
}

function drawPlot(points) {
  const canvas = $("plot"), ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height, pad = 30;
  ctx.fillStyle = "#0b0d10"; ctx.fillRect(0, 0, W, H);
  ctx.strokeStyle = "#333"; ctx.lineWidth = 1;
  for (let i = 0; i <= 4; i++) { const y = pad / 2 + (H - pad) * i / 4; ctx.beginPath(); ctx.moveTo(pad, y); ctx.lineTo(W - pad, y); ctx.stroke(); }
  if (!points.length) return;
  const span = 20, maxPsr = Math.max(10, ...points.map((p) => Math.max(p[1] ?? 0, p[2] ?? 0))) * 1.1;
  const maxDepth = Math.max(1, ...points.map((p) => p[3] ?? 0)) * 1.1;
  const X = (t) => pad + (W - 2 * pad) * (1 + t / span), Y = (v, max) => H - pad / 2 - (H - pad) * Math.max(0, v) / max;
  const series = [[1, "#4fc3f7", maxPsr], [2, "#ffd54f", maxPsr], [3, "#ba68c8", maxDepth], [4, "#ef5350", 2.2]];
  for (const [index, color, max] of series) {
    ctx.strokeStyle = color; ctx.lineWidth = index === 4 ? 2.5 : 1.5; ctx.beginPath();
    let drawing = false;
    for (const p of points) {
      const v = p[index];
      if (v === null || v < 0) { drawing = false; continue; }
      const px = X(p[0]), py = Y(v, max);
      if (drawing) ctx.lineTo(px, py); else ctx.moveTo(px, py);
      drawing = true;
    }
    ctx.stroke();
  }
  ctx.fillStyle = "#8892a0"; ctx.font = "11px system-ui";
  ctx.fillText(`PSR ${maxPsr.toFixed(0)}`, 2, 12); ctx.fillText(`${maxDepth.toFixed(1)} m`, W - pad + 2, 12);
  ctx.fillText(`-${span} s`, pad, H - 2); ctx.fillText("now", W - pad - 18, H - 2);
}

function drawMap(routes) {
  const canvas = $("map"), ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  ctx.fillStyle = "#0b0d10"; ctx.fillRect(0, 0, W, H);
  const all = [...routes.robot, ...routes.person];
  if (!all.length) return;
  const xs = all.map((p) => p[0]), ys = all.map((p) => p[1]);
  const minX = Math.min(...xs), maxX = Math.max(...xs), minY = Math.min(...ys), maxY = Math.max(...ys);
  const scale = (Math.min(W, H) - 40) / Math.max(1, maxX - minX, maxY - minY);
  const cx = (minX + maxX) / 2, cy = (minY + maxY) / 2;
  const P = (p) => [W / 2 + (p[0] - cx) * scale, H / 2 - (p[1] - cy) * scale];
  ctx.strokeStyle = "#2a2f37"; ctx.lineWidth = 1;
  for (let m = Math.floor(minX); m <= Math.ceil(maxX); m++) { const [x] = P([m, 0]); ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, H); ctx.stroke(); }
  for (let m = Math.floor(minY); m <= Math.ceil(maxY); m++) { const [, y] = P([0, m]); ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(W, y); ctx.stroke(); }
  for (const [name, color] of [["person", "#ff3b30"], ["robot", "#3d7bff"]]) {
    const route = routes[name];
    if (!route.length) continue;
    ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath();
    route.forEach((p, i) => { const [x, y] = P(p); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
    ctx.stroke();
    const [x, y] = P(route[route.length - 1]);
    ctx.fillStyle = color; ctx.beginPath(); ctx.arc(x, y, 5, 0, 2 * Math.PI); ctx.fill();
  }
  ctx.fillStyle = "#8892a0"; ctx.font = "11px system-ui"; ctx.fillText("grid 1 m", 4, H - 4);
}

function drawServices(services) {
  const body = document.querySelector("#services tbody");
  body.replaceChildren(...services.map((s) => {
    const row = document.createElement("tr");
    row.dataset.service = s.name; row.dataset.status = s.status;
    const status = s.status === "ok" ? (s.state || "ok") : s.status === "down"
      ? (s.alive === false ? "down (gone)" : `down (no health ${fmt(s.health_age_s, 1)} s)`) : s.status;
    for (const [text, cls] of [[s.name, ""], [status, "st"], [s.frames_in, ""], [s.frames_out, ""], [s.dropped, ""], [s.rejected, ""]]) {
      const cell = document.createElement("td"); cell.textContent = text; if (cls) cell.className = cls; row.appendChild(cell);
    }
    return row;
  }));
}

$("ws-url").textContent = `ws://${location.hostname}:8765`;
pollState();
pollRoutes();
