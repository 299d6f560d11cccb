// The operator dashboard: site map, live objects and tracks, event list with filters and
// acknowledgement, node health, history playback. Plain JS, no library, no CDN.
// Data: the central's JSON API (session cookie) and its Server-Sent Events (/api/stream).
"use strict";

const PAGE = 100;            // events per page
const MAX_ROWS = 1000;       // most rows the list keeps while live events arrive
const TRACK_S = 30;          // seconds of track drawn behind a live object
const EVENT_MARK_S = 60;     // seconds an event stays marked on the live map
const PLAYBACK_MAX = 50000;  // most OOIs and events a history range loads
const SVG_NS = "http://www.w3.org/2000/svg";
const EARTH_R = 6371007.2;   // as the server's site plan (_dashboard.EARTH_RADIUS_M)

const state = {
  csrf: "", user: "", site: null, nodes: [], events: new Map(), nextBefore: null,
  live: [], tracks: new Map(), playback: null, bounds: null, stream: null, loadSeq: 0,
};

const $ = (id) => document.getElementById(id);

function showError(msg) {
  const el = $("error");
  el.textContent = msg;
  el.hidden = !msg;
}

async function api(path, options = {}) {
  const resp = await fetch(path, {credentials: "same-origin", ...options});
  if (resp.status === 401) {
    window.location.assign("/login");
    throw new Error("not logged in");
  }
  if (!resp.ok) {
    let detail = `HTTP ${resp.status}`;
    try { detail = (await resp.json()).detail || detail; } catch (_e) { /* not JSON */ }
    throw new Error(detail);
  }
  return resp.json();
}

// -- time -------------------------------------------------------------------------------

function nsToDate(ns) { return new Date(Number(ns) / 1e6); }
function fmtTime(ns) {
  const d = nsToDate(ns);
  const p = (n, w = 2) => String(n).padStart(w, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())} ` +
    `${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}`;
}
// A datetime-local input's value (local time) → ns since 1970 as a decimal string.
function inputNs(id) {
  const v = $(id).value;
  if (!v) return null;
  const ms = new Date(v).getTime();
  return Number.isFinite(ms) ? (BigInt(ms) * 1000000n).toString() : null;
}
function toInput(ms) {
  const d = new Date(ms - new Date(ms).getTimezoneOffset() * 60000);
  return d.toISOString().slice(0, 19);
}

// -- filters and the event list ---------------------------------------------------------

function filters() {
  const f = {};
  for (const [key, id] of [["node_id", "f-node"], ["kind", "f-kind"],
    ["object_class", "f-class"], ["rule", "f-zone"], ["acknowledged", "f-ack"]]) {
    if ($(id).value) f[key] = $(id).value;
  }
  const since = inputNs("f-since"), until = inputNs("f-until");
  if (since) f.since_unix_ns = since;
  if (until) f.until_unix_ns = until;
  return f;
}

function matches(ev, f) {
  if (f.node_id && ev.node_id !== f.node_id) return false;
  if (f.kind && ev.kind !== f.kind) return false;
  if (f.object_class && ev.object_class !== f.object_class) return false;
  if (f.rule && ev.rule !== f.rule) return false;
  if (f.acknowledged === "true" && !ev.acknowledged_by) return false;
  if (f.acknowledged === "false" && ev.acknowledged_by) return false;
  if (f.since_unix_ns && BigInt(Math.round(ev.wall_time_unix_ns)) < BigInt(f.since_unix_ns)) return false;
  if (f.until_unix_ns && BigInt(Math.round(ev.wall_time_unix_ns)) >= BigInt(f.until_unix_ns)) return false;
  return true;
}

function cell(tr, text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

function ackCell(td, ev) {
  td.replaceChildren();
  if (ev.acknowledged_by) {
    const who = document.createElement("span");
    who.className = "who";
    who.textContent = `✓ ${ev.acknowledged_by} ${fmtTime(ev.acknowledged_unix_ns).slice(11)}`;
    td.appendChild(who);
  } else {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "ack-button";
    b.textContent = "Acknowledge";
    b.addEventListener("click", () => acknowledge(ev.id, b));
    td.appendChild(b);
  }
}

function eventRow(ev, fresh) {
  const tr = document.createElement("tr");
  tr.dataset.id = ev.id;
  tr.dataset.kind = ev.kind;
  tr.dataset.node = ev.node_id;
  tr.dataset.track = ev.track_id;
  if (ev.acknowledged_by) tr.classList.add("acked");
  if (fresh) {
    tr.classList.add("fresh");
    tr.dataset.shownMs = String(performance.timeOrigin + performance.now());
  }
  cell(tr, "", "mark").appendChild(document.createElement("i"));
  cell(tr, fmtTime(ev.wall_time_unix_ns));
  cell(tr, ev.node_id);
  cell(tr, ev.kind);
  cell(tr, ev.rule || "—");
  cell(tr, ev.object_class);
  cell(tr, ev.track_id >= 0 ? String(ev.track_id) : "—");
  ackCell(cell(tr, "", "ack"), ev);
  return tr;
}

async function loadEvents(more = false) {
  const seq = ++state.loadSeq;
  const f = filters();
  const q = new URLSearchParams({...f, limit: String(PAGE), total: more ? "false" : "true"});
  if (more && state.nextBefore) q.set("before_id", String(state.nextBefore));
  const page = await api(`/api/dashboard/events?${q}`);
  if (seq !== state.loadSeq) return;  // a newer load (filter change) superseded this one
  const body = $("events-body");
  if (!more) {
    body.replaceChildren();
    state.events.clear();
  }
  const frag = document.createDocumentFragment();
  for (const ev of page.events) {
    if (state.events.has(ev.id)) continue;
    state.events.set(ev.id, ev);
    frag.appendChild(eventRow(ev, false));
  }
  body.appendChild(frag);
  state.nextBefore = page.next_before_id;
  $("events-more").hidden = !page.next_before_id;
  if (page.total !== null) {
    state.total = page.total;
    $("events-total").textContent = `${page.total} matching`;
  }
  drawEvents();
}

function addLiveEvent(ev) {
  if (state.events.has(ev.id) || !matches(ev, filters())) {
    drawEvents();
    return;
  }
  state.events.set(ev.id, ev);
  const body = $("events-body");
  // Newest first: insert before the first row with a lower id.
  let before = null;
  for (const tr of body.children) {
    if (Number(tr.dataset.id) < ev.id) { before = tr; break; }
  }
  body.insertBefore(eventRow(ev, true), before);
  // A dashboard left open for hours: keep the newest MAX_ROWS, the rest is a page away.
  while (body.children.length > MAX_ROWS) {
    const last = body.lastElementChild;
    state.events.delete(Number(last.dataset.id));
    last.remove();
    state.nextBefore = Number(body.lastElementChild.dataset.id);
    $("events-more").hidden = false;
  }
  if (state.total !== undefined) {
    state.total += 1;
    $("events-total").textContent = `${state.total} matching`;
  }
  drawEvents();
}

function applyAck(ack) {
  const ev = state.events.get(ack.event_id);
  if (!ev) return;
  ev.acknowledged_by = ack.operator;
  ev.acknowledged_unix_ns = ack.acknowledged_unix_ns;
  const tr = $("events-body").querySelector(`tr[data-id="${ack.event_id}"]`);
  if (tr) {
    tr.classList.add("acked");
    ackCell(tr.querySelector("td.ack"), ev);
  }
  drawEvents();
}

async function acknowledge(id, button) {
  button.disabled = true;
  try {
    const ack = await api(`/api/events/${id}/ack`, {
      method: "POST",
      headers: {"Content-Type": "application/json", "X-CSRF-Token": state.csrf},
      body: JSON.stringify({note: ""}),
    });
    applyAck(ack);
    showError("");
  } catch (e) {
    button.disabled = false;
    showError(`acknowledging failed: ${e.message}`);
  }
}

function fillSelect(id, values) {
  const sel = $(id);
  const keep = sel.value;
  const first = sel.options[0];
  sel.replaceChildren(first);
  for (const v of values) {
    const o = document.createElement("option");
    o.value = v;
    o.textContent = v;
    sel.appendChild(o);
  }
  sel.value = keep;
}

async function loadFacets() {
  const f = await api("/api/dashboard/facets");
  fillSelect("f-node", f.node_id);
  fillSelect("f-kind", f.kind);
  fillSelect("f-class", f.object_class);
  fillSelect("f-zone", f.rule);
}

function noteFacets(ev) {
  for (const [id, v] of [["f-node", ev.node_id], ["f-kind", ev.kind],
    ["f-class", ev.object_class], ["f-zone", ev.rule]]) {
    if (!v) continue;
    const sel = $(id);
    if (![...sel.options].some((o) => o.value === v)) {
      const o = document.createElement("option");
      o.value = v;
      o.textContent = v;
      sel.appendChild(o);
    }
  }
}

// -- node health ------------------------------------------------------------------------

function ago(s) {
  s = Math.max(0, s);
  if (s < 120) return `${s.toFixed(0)} s ago`;
  if (s < 7200) return `${(s / 60).toFixed(0)} min ago`;
  if (s < 172800) return `${(s / 3600).toFixed(0)} h ago`;
  return `${(s / 86400).toFixed(0)} days ago`;
}

function renderNodes() {
  const body = $("nodes-body");
  body.replaceChildren();
  const now = Date.now();
  for (const n of state.nodes) {
    const tr = document.createElement("tr");
    tr.dataset.node = n.node_id;
    const age = (now - Number(n.last_seen_unix_ns) / 1e6) / 1000;
    if (age > 30) tr.classList.add("stale");
    const num = (v, d, unit) => (v === null || v === undefined ? "—" : `${Number(v).toFixed(d)}${unit}`);
    cell(tr, n.node_id);
    cell(tr, `${fmtTime(n.last_seen_unix_ns)} (${ago(age)})`, "last-seen");
    cell(tr, num(n.clock_offset_s, 3, " s"));
    cell(tr, num(n.queue_depth, 0, ""));
    cell(tr, num(n.dropped_frames, 0, ""));
    cell(tr, num(n.cpu_percent, 0, " %"));
    cell(tr, n.outbox_messages === null ? "—" : `${n.outbox_messages} msg`);
    cell(tr, String(n.boot_epoch));
    body.appendChild(tr);
  }
  drawNodes();
}

// -- the map ----------------------------------------------------------------------------

function svg(tag, attrs, parent) {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (parent) parent.appendChild(el);
  return el;
}

// A stored row's position in the site frame's metres, or null.
function localXY(row) {
  const site = state.site;
  const frame = site ? site.frame : null;
  if (row.x_m !== null && row.x_m !== undefined && (!frame || row.frame === frame || !row.frame)) {
    return [row.x_m, row.y_m];
  }
  if (site && site.origin && row.lat_deg !== null && row.lat_deg !== undefined) {
    const lat0 = site.origin.lat * Math.PI / 180;
    return [(row.lon_deg - site.origin.lon) * Math.PI / 180 * EARTH_R * Math.cos(lat0),
      (row.lat_deg - site.origin.lat) * Math.PI / 180 * EARTH_R];
  }
  if (row.x_m !== null && row.x_m !== undefined) return [row.x_m, row.y_m];
  return null;
}

function grow(b, x, y) {
  if (!b) return [x, y, x, y];
  return [Math.min(b[0], x), Math.min(b[1], y), Math.max(b[2], x), Math.max(b[3], y)];
}

function mapBounds() {
  if (state.site) return state.site.bounds;
  let b = state.bounds;
  for (const p of state.live) { const xy = localXY(p); if (xy) b = grow(b, xy[0], xy[1]); }
  for (const ev of state.events.values()) { const xy = localXY(ev); if (xy) b = grow(b, xy[0], xy[1]); }
  state.bounds = b;
  return b || [-10, -10, 10, 10];
}

// Site metres → SVG user units (the viewBox is 1000 × 640; y up on the site, down in SVG).
function projector() {
  const [x0, y0, x1, y1] = mapBounds();
  const w = Math.max(x1 - x0, 1), h = Math.max(y1 - y0, 1);
  const k = 0.92 * Math.min(1000 / w, 640 / h);
  const ox = (1000 - k * w) / 2, oy = (640 - k * h) / 2;
  const f = (x, y) => [ox + (x - x0) * k, oy + (y1 - y) * k];
  f.k = k;
  return f;
}

function drawSite() {
  const g = $("layer-site");
  g.replaceChildren();
  const site = state.site;
  if (!site) return;
  const P = projector();
  const path = (rings) => rings.map((r) => "M" + r.map(([x, y]) => P(x, y).map((v) => v.toFixed(1)).join(",")).join("L") + "Z").join("");
  svg("path", {d: path(site.outline), fill: "#1b232c", stroke: "#5d6b7a", "stroke-width": 2}, g);
  for (const z of site.zones) {
    svg("path", {d: path(z.rings), fill: "#22384d", "fill-opacity": 0.6, stroke: "#4f7fa8",
      "stroke-dasharray": "6 3", class: "zone", "data-zone": z.name}, g);
    const pts = z.rings[0];
    const cx = pts.reduce((s, p) => s + p[0], 0) / pts.length;
    const cy = pts.reduce((s, p) => s + p[1], 0) / pts.length;
    const [sx, sy] = P(cx, cy);
    svg("text", {x: sx, y: sy, "text-anchor": "middle", class: "zone-label"}, g).textContent = z.name;
  }
}

function drawNodes() {
  const gf = $("layer-fov"), gn = $("layer-nodes");
  gf.replaceChildren();
  gn.replaceChildren();
  if (!state.site) return;
  const P = projector();
  const health = new Map(state.nodes.map((n) => [n.node_id, n]));
  for (const n of state.site.nodes) {
    const [sx, sy] = P(n.x_m, n.y_m);
    if (n.heading_deg !== null && n.fov_deg !== null && n.range_m !== null) {
      const r = n.range_m * P.k;
      const a0 = (n.heading_deg - n.fov_deg / 2) * Math.PI / 180;
      const a1 = (n.heading_deg + n.fov_deg / 2) * Math.PI / 180;
      // Compass bearings: 0 = north (up), clockwise.
      const pt = (a) => [sx + r * Math.sin(a), sy - r * Math.cos(a)];
      const [ax, ay] = pt(a0), [bx, by] = pt(a1);
      const large = n.fov_deg > 180 ? 1 : 0;
      svg("path", {d: `M${sx},${sy}L${ax},${ay}A${r},${r} 0 ${large} 1 ${bx},${by}Z`,
        fill: "#f5d33d", "fill-opacity": 0.08, stroke: "#f5d33d", "stroke-opacity": 0.4,
        class: "fov", "data-node": n.node_id}, gf);
    }
    const h = health.get(n.node_id);
    const age = h ? (Date.now() - Number(h.last_seen_unix_ns) / 1e6) / 1000 : Infinity;
    svg("rect", {x: sx - 6, y: sy - 6, width: 12, height: 12,
      fill: age < 30 ? "#f5d33d" : "#7a6a2a", stroke: "#000", class: "node",
      "data-node": n.node_id}, gn);
    svg("text", {x: sx + 9, y: sy - 8, class: "node-label"}, gn).textContent = n.node_id;
  }
}

function drawObjects(points, tracks) {
  const go = $("layer-objects"), gt = $("layer-tracks");
  go.replaceChildren();
  gt.replaceChildren();
  const P = projector();
  for (const pts of tracks.values()) {
    if (pts.length < 2) continue;
    svg("polyline", {points: pts.map(([x, y]) => P(x, y).map((v) => v.toFixed(1)).join(",")).join(" "),
      fill: "none", stroke: "#3dd6f5", "stroke-opacity": 0.5, "stroke-width": 2, class: "track"}, gt);
  }
  for (const p of points) {
    const xy = localXY(p);
    if (!xy) continue;
    const [sx, sy] = P(xy[0], xy[1]);
    const c = svg("circle", {cx: sx, cy: sy, r: 6, fill: "#3dd6f5", stroke: "#06343e",
      class: "object", "data-node": p.node_id, "data-track": p.track_id}, go);
    svg("title", {}, c).textContent = `${p.node_id} track ${p.track_id} (${p.object_class})`;
  }
}

function drawEvents(list) {
  const g = $("layer-events");
  g.replaceChildren();
  const P = projector();
  let events = list;
  if (!events) {
    if (state.playback) return;
    let newest = 0;
    for (const e of state.events.values()) newest = Math.max(newest, Number(e.received_unix_ns));
    events = [...state.events.values()].filter((e) => Number(e.received_unix_ns) > newest - EVENT_MARK_S * 1e9);
  }
  for (const ev of events) {
    const xy = localXY(ev);
    if (!xy) continue;
    const [sx, sy] = P(xy[0], xy[1]);
    svg("circle", {cx: sx, cy: sy, r: 9, fill: ev.acknowledged_by ? "#4caf50" : "#ff6600",
      stroke: "#000", class: "event-marker", "data-id": ev.id}, g);
  }
}

function applyLive(positions) {
  state.live = positions;
  if (state.playback) return;
  const now = Date.now() / 1000;
  const seen = new Set();
  for (const p of positions) {
    const xy = localXY(p);
    if (!xy) continue;
    const key = `${p.node_id}/${p.track_id}`;
    seen.add(key);
    const pts = state.tracks.get(key) || [];
    const last = pts[pts.length - 1];
    if (!last || last[0] !== xy[0] || last[1] !== xy[1]) pts.push([xy[0], xy[1], now]);
    while (pts.length && pts[0][2] < now - TRACK_S) pts.shift();
    state.tracks.set(key, pts);
  }
  for (const key of [...state.tracks.keys()]) if (!seen.has(key)) state.tracks.delete(key);
  drawObjects(positions, state.tracks);
}

function redrawMap() {
  drawSite();
  drawNodes();
  if (state.playback) scrub();
  else { drawObjects(state.live, state.tracks); drawEvents(); }
}

// -- history playback -------------------------------------------------------------------

async function loadPlayback() {
  const since = inputNs("pb-since"), until = inputNs("pb-until");
  if (!since || !until || BigInt(since) >= BigInt(until)) {
    $("pb-info").textContent = "give a time range: from before until";
    return;
  }
  const q = new URLSearchParams({since_unix_ns: since, until_unix_ns: until});
  $("pb-info").textContent = "loading…";
  // Oldest first, as stored: the whole range up to the limits (said when reached).
  const [oois, events] = await Promise.all([
    api(`/api/oois?${q}&limit=${PLAYBACK_MAX}`),
    api(`/api/events?${q}&limit=${PLAYBACK_MAX}`),
  ]);
  state.playback = {since: Number(since), until: Number(until), oois, events};
  $("pb-time").disabled = false;
  $("pb-time").value = "1000";
  $("pb-live").disabled = false;
  $("map-mode").textContent = "history";
  const cut = oois.length >= PLAYBACK_MAX || events.length >= PLAYBACK_MAX;
  $("pb-info").textContent = `${oois.length} objects, ${events.length} events` +
    (cut ? ` (the first ${PLAYBACK_MAX} of each: narrow the range)` : "");
  scrub();
}

function scrub() {
  const pb = state.playback;
  if (!pb) return;
  const t = pb.since + (pb.until - pb.since) * Number($("pb-time").value) / 1000;
  $("pb-clock").textContent = fmtTime(t);
  const current = new Map(), tracks = new Map();
  for (const o of pb.oois) {
    const w = Number(o.wall_time_unix_ns);
    if (w > t || w < t - TRACK_S * 1e9) continue;
    const xy = localXY(o);
    if (!xy) continue;
    const key = `${o.node_id}/${o.track_id}`;
    if (!tracks.has(key)) tracks.set(key, []);
    tracks.get(key).push([xy[0], xy[1], w]);
    if (w >= t - 2e9) current.set(key, o);  // seen in the last 2 s: drawn as an object
  }
  drawObjects([...current.values()], tracks);
  drawEvents(pb.events.filter((e) => Number(e.wall_time_unix_ns) <= t &&
    Number(e.wall_time_unix_ns) > t - EVENT_MARK_S * 1e9));
}

function backToLive() {
  state.playback = null;
  $("pb-time").disabled = true;
  $("pb-live").disabled = true;
  $("map-mode").textContent = "live";
  $("pb-clock").textContent = "";
  redrawMap();
}

// -- live stream ------------------------------------------------------------------------

function connect() {
  const es = new EventSource("/api/stream");
  state.stream = es;
  const status = $("live-status");
  es.addEventListener("hello", (m) => {
    status.textContent = "live";
    status.className = "status-on";
    const {max_event_id: maxId} = JSON.parse(m.data);
    let newest = 0;
    for (const id of state.events.keys()) newest = Math.max(newest, id);
    if (state.loaded && maxId > newest) loadEvents().catch((e) => showError(e.message));
  });
  es.addEventListener("event", (m) => {
    const ev = JSON.parse(m.data);
    noteFacets(ev);
    addLiveEvent(ev);
  });
  es.addEventListener("ack", (m) => applyAck(JSON.parse(m.data)));
  es.addEventListener("live", (m) => applyLive(JSON.parse(m.data)));
  es.addEventListener("nodes", (m) => { state.nodes = JSON.parse(m.data); renderNodes(); });
  es.addEventListener("resync", () => {
    loadEvents().catch((e) => showError(e.message));
    api("/api/nodes").then((n) => { state.nodes = n; renderNodes(); }).catch(() => {});
  });
  es.onerror = () => {
    status.textContent = "reconnecting…";
    status.className = "status-off";
    // EventSource retries by itself; after a logout or expiry the session check sends us
    // to the login page.
    api("/api/session").catch(() => {});
  };
}

// -- start ------------------------------------------------------------------------------

async function main() {
  const t0 = performance.now();
  // Everything the first view needs, in parallel; the live stream opens afterwards (its
  // "hello" names the newest event id, so an event stored in between is not missed).
  const [session, site, nodes, live] = await Promise.all([
    api("/api/session"), api("/api/site"), api("/api/nodes"), api("/api/live"), loadEvents(),
  ]);
  state.csrf = session.csrf_token;
  $("user").textContent = session.username;
  state.site = site;
  state.nodes = nodes;
  $("site-name").textContent = site ? site.name : "(no site plan: --site)";
  renderNodes();
  applyLive(live);
  redrawMap();
  state.loaded = true;
  document.body.dataset.loadedMs = String(performance.now() - t0);  // this script's part
  document.body.dataset.navigationMs = String(performance.now());  // since the navigation
  connect();
  loadFacets().catch((e) => showError(e.message));

  for (const id of ["f-node", "f-kind", "f-class", "f-zone", "f-ack", "f-since", "f-until"]) {
    $(id).addEventListener("change", () => loadEvents().catch((e) => showError(e.message)));
  }
  $("f-clear").addEventListener("click", () => {
    for (const id of ["f-node", "f-kind", "f-class", "f-zone", "f-ack", "f-since", "f-until"]) $(id).value = "";
    loadEvents().catch((e) => showError(e.message));
  });
  $("events-more").addEventListener("click", () => loadEvents(true).catch((e) => showError(e.message)));
  const now = Date.now();
  $("pb-since").value = toInput(now - 3600e3);
  $("pb-until").value = toInput(now);
  $("pb-load").addEventListener("click", () => loadPlayback().catch((e) => showError(e.message)));
  $("pb-time").addEventListener("input", scrub);
  $("pb-live").addEventListener("click", backToLive);
  $("logout").addEventListener("click", async () => {
    await fetch("/api/logout", {method: "POST", headers: {"X-CSRF-Token": state.csrf}});
    window.location.assign("/login");
  });
  setInterval(renderNodes, 5000);  // "s ago" ages only: no request
}

main().catch((e) => showError(`the dashboard cannot load: ${e.message}`));
