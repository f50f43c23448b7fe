// Live flyable-path preview: plan the draft on every edit, draw the path, fill the
// feasibility panel.
//
// Scheduling: an edit sends its request at once, from its change event, so that the
// server plans while the page redraws its lists and inspector; more edits in the same
// task are one more request, sent at its end. A discrete edit aborts a discrete
// request in flight (its answer would be stale); while dragging, requests are
// throttled instead (one in flight, the newest draft sent when it returns, the drag's
// end too): aborting at every move would leave the planner working on drafts nobody
// sees (the server plans an aborted request to its end) and never finishing one.
// Answers older than the one drawn are dropped.
//
// While dragging, the planner's path is a round trip or two behind the pointer. So
// that the operator sees at once where the dragged item takes the route, each move
// draws a provisional line (dashed, labelled "provisional") from the item's
// neighbours through it, and the planner's path, older than the pointer, is greyed;
// both go when the planner's path of the newest draft is drawn.

import { api, problemText } from "./api.js";
import { bankDeg, kappaOfBank, tangentPlane, turnSpeedMS } from "./geo.js";
import { climbLimits, legGradients } from "./profile.js";
import { add, fill, fmt, fmtDuration, fmtLength, h } from "./ui.js";

const L = window.L;
const SAMPLE_DT_S = 0.25; // 3.5 m between samples at 14 m/s; heading changes catch cusps
// While dragging: half the samples (7 m apart; the classification's heading changes still
// catch a cusp), a shorter answer to plan, send and draw; the drag's end asks at SAMPLE_DT_S.
const LIVE_SAMPLE_DT_S = 0.5;
// The sample arrays the page draws from (path, heading, curvature): not t, a or j, 40 % of
// the answer's bytes.
const SAMPLE_FIELDS = "p,v,kappa";
const NEAR_RATIO = 0.9; // "near the limit" above 90 % of it
const CHEVRON_EVERY_M = 90;
export const PATH_COLOURS = { ok: "#2563eb", near: "#f59e0b", over: "#dc2626" };

/**
 * Per-interval class of a sampled path: "ok", "near" or "over" its limit.
 *
 * Curvature of an interval is the largest of |kappa| at its ends and its heading
 * change over its length, so that a cusp shorter than the sample step still shows.
 * The limit is kappa_max on Bernstein legs and the bank limit everywhere (loiters
 * are bounded by bank only). An interval is "over" where the server also reports the
 * leg in violation (it applies the planner's tolerance); past the limit without that,
 * it is "near".
 */
export function classifyPath(samples, violations, settings) {
  const V = turnSpeedMS(settings); // the bank downwind, in the wind planned for
  const kmax = settings.kappa_max;
  const bankLimit = settings.bank_limit_deg;
  const flagged = new Map();
  for (const v of violations || []) {
    if (!flagged.has(v.leg)) flagged.set(v.leg, new Set());
    flagged.get(v.leg).add(v.kind);
  }
  const { p, v, kappa, kind } = samples;
  const leg = reportLegOf(samples);
  const n = p.length;
  const out = [];
  const heading = (i) => Math.atan2(v[i][1], v[i][0]);
  for (let i = 0; i + 1 < n; i += 1) {
    const ds = Math.hypot(p[i + 1][0] - p[i][0], p[i + 1][1] - p[i][1]);
    let dpsi = heading(i + 1) - heading(i);
    dpsi = Math.atan2(Math.sin(dpsi), Math.cos(dpsi));
    const k = Math.max(Math.abs(kappa[i]), Math.abs(kappa[i + 1]), ds > 1e-3 ? Math.abs(dpsi) / ds : 0);
    const bank = bankDeg(k, V);
    const bernstein = kind[i] === "bernstein";
    const ratio = Math.max(bank / bankLimit, bernstein ? k / kmax : 0);
    const flags = flagged.get(leg[i]);
    const overBank = bank > bankLimit + 1e-6;
    const overKappa = bernstein && k > kmax * (1 + 1e-6);
    let cls = ratio >= NEAR_RATIO ? "near" : "ok";
    if (flags && ((overBank && flags.has("bank")) || (overKappa && flags.has("kappa")))) cls = "over";
    out.push({ cls, ratio, k, bank, leg: leg[i] });
  }
  // A leg the server flags but whose samples never pass the limit: all of it is suspect.
  for (const legIndex of flagged.keys()) {
    const mine = out.filter((x) => x.leg === legIndex);
    if (mine.length && !mine.some((x) => x.cls === "over")) for (const x of mine) x.cls = "over";
  }
  return out;
}

/**
 * The report's leg index of each sample. Samples carry the planner's leg number, the
 * report and its violations count legs 0, 1, ... in flying order: the same sequence,
 * numbered differently where the planner adds legs of its own (a join, a final loiter).
 */
export function reportLegOf(samples) {
  if (samples.reportLeg) return samples.reportLeg;
  const order = new Map();
  samples.reportLeg = samples.leg.map((n) => {
    if (!order.has(n)) order.set(n, order.size);
    return order.get(n);
  });
  return samples.reportLeg;
}

/**
 * Violations of a preview: the server's (its report samples the reference itself, so a
 * join the solver called "solved" at κ 19 1/m is a violation there), legs past the bank
 * limit, and, from the profile, legs steeper than the climb or descent limit.
 */
export function allViolations(result, settings) {
  const out = [...(result.violations || [])];
  const has = (leg, kind) => out.some((v) => v.leg === leg && v.kind === kind);
  // Bank, not κ max: a leg's sampled |κ| passes κ max by design where it eases into a
  // loiter tighter than κ max (the paper mission's 45 m loiters), within the bank limit.
  for (const leg of (result.report && result.report.legs) || []) {
    if (leg.max_bank_deg > settings.bank_limit_deg + 0.5 && !has(leg.index, "bank")) out.push({ leg: leg.index, kind: "bank" });
  }
  for (const [index, g] of legGradients(result, settings)) {
    if (g.over_climb && !has(index, "climb")) out.push({ leg: index, kind: "climb" });
    if (g.over_descent && !has(index, "descent")) out.push({ leg: index, kind: "descent" });
  }
  return out.sort((a, b) => a.leg - b.leg);
}

/** Draw a planned path into `group`: casing, coloured runs, chevrons, worst points. */
export function drawPath(group, result, settings, { faded = false } = {}) {
  group.clearLayers();
  const s = result.samples;
  if (!s || !s.p || s.p.length < 2) return { intervals: [] };
  const plane = tangentPlane(s.home);
  const pts = s.p.map(([e, n, u]) => plane.toLatLng(e, n, u));
  const violations = allViolations(result, settings);
  const turning = violations.filter((v) => v.kind === "kappa" || v.kind === "bank");
  const intervals = classifyPath(s, turning, settings);
  const pane = "pathPane";
  // Legs in violation get a red halo along all of their length: the leg as planned
  // cannot be flown, even where its own curvature is fine.
  const flagged = new Set(violations.map((v) => v.leg));
  let runStart = null;
  for (let i = 0; i <= intervals.length; i += 1) {
    const inLeg = i < intervals.length && flagged.has(intervals[i].leg);
    if (inLeg && runStart === null) runStart = i;
    if (!inLeg && runStart !== null) {
      L.polyline(pts.slice(runStart, i + 1), { pane, className: "path-halo", weight: 16, interactive: false }).addTo(group);
      runStart = null;
    }
  }
  L.polyline(pts, { pane, className: "path-casing", weight: faded ? 5 : 8, interactive: false }).addTo(group);
  let start = 0;
  const flush = (end) => {
    const cls = intervals[start].cls;
    L.polyline(pts.slice(start, end + 1), {
      pane,
      className: `path path-${cls}${faded ? " faded" : ""}`,
      color: PATH_COLOURS[cls],
      weight: cls === "over" ? 6 : 4,
      interactive: false, // a click on the path is a click on the map: it adds a waypoint
    }).addTo(group);
  };
  for (let i = 1; i < intervals.length; i += 1) {
    if (intervals[i].cls !== intervals[start].cls) {
      flush(i);
      start = i;
    }
  }
  flush(intervals.length);
  // Chevrons show which way the aircraft flies.
  let run = CHEVRON_EVERY_M / 2;
  for (let i = 0; i + 1 < s.p.length; i += 1) {
    const de = s.p[i + 1][0] - s.p[i][0];
    const dn = s.p[i + 1][1] - s.p[i][1];
    run += Math.hypot(de, dn);
    if (run < CHEVRON_EVERY_M) continue;
    run = 0;
    const deg = (Math.atan2(de, dn) * 180) / Math.PI;
    L.marker(pts[i], {
      pane: "chevronPane",
      interactive: false,
      keyboard: false,
      icon: L.divIcon({
        className: "gcs-icon chevron",
        html: `<span style="transform: rotate(${deg - 90}deg)">›</span>`,
        iconSize: [14, 14],
        iconAnchor: [7, 7],
      }),
    }).addTo(group);
  }
  // The worst point of each leg in violation.
  const worst = new Map();
  intervals.forEach((x, i) => {
    if (x.cls !== "over") return;
    if (!worst.has(x.leg) || x.ratio > intervals[worst.get(x.leg)].ratio) worst.set(x.leg, i);
  });
  const reportLegs = (result.report && result.report.legs) || [];
  for (const [legIndex, i] of worst) {
    // The tooltip gives the leg's figures as the panel does (the report's, on a fine
    // step), not the heading change across one coarse interval, which at a cusp reads
    // as a far tighter radius than the path has.
    const leg = reportLegs.find((l) => l.index === legIndex);
    const k = leg ? leg.max_abs_kappa : intervals[i].k;
    const bank = leg ? leg.max_bank_deg : intervals[i].bank;
    L.marker(pts[i], {
      pane: "chevronPane",
      keyboard: false,
      icon: L.divIcon({ className: "gcs-icon violation-mark", html: "<span>!</span>", iconSize: [22, 22], iconAnchor: [11, 11] }),
    })
      .bindTooltip(
        `Leg ${legIndex}: radius ${fmt(1 / k, 1, "m")} (κ ${k.toFixed(3)} 1/m), bank ${fmt(bank, 0)}°`,
        { direction: "top", offset: [0, -10] },
      )
      .addTo(group);
  }
  return { intervals, latlngs: pts };
}

/**
 * A leg in words: "loiter 5", "waypoints 1–4", "final loiter (automatic)" for the loiter
 * the planner adds after a last waypoint, "joining" and "holding" for its own legs.
 */
export function legLabel(leg, mission = null) {
  const items = leg.items || [];
  if (leg.kind === "hold") return "holding";
  if (leg.kind === "join") return "joining";
  if (leg.kind === "loiter") {
    const item = mission && items.length ? mission.items[items[0]] : null;
    if (!items.length || (mission && (!item || item.kind !== "loiter"))) return "final loiter (automatic)";
    return `loiter ${items[0]}`;
  }
  if (!items.length) return "joining";
  return items.length === 1 ? `waypoint ${items[0]}` : `waypoints ${items[0]}–${items[items.length - 1]}`;
}

const compass = (deg) => (deg === null || !Number.isFinite(deg) ? "—" : `${String(Math.round(deg) % 360).padStart(3, "0")}°`);

export class Preview extends EventTarget {
  constructor(mapView, draft, panel) {
    super();
    this.mapView = mapView;
    this.map = mapView.map;
    this.draft = draft;
    this.panel = panel;
    this.map.createPane("pathPane").style.zIndex = 420;
    this.map.createPane("provisionalPane").style.zIndex = 430;
    this.map.getContainer().append(
      h("div", { class: "provisional-note", role: "status" }, h("span", { class: "swatch provisional" }), "Provisional: straight lines while the planner works"),
    );
    this.map.createPane("chevronPane").style.zIndex = 640;
    this.group = L.layerGroup().addTo(this.map);
    this.provisional = L.layerGroup().addTo(this.map);
    this.provisionalSeq = 0; // the live edit the provisional line shows; 0: none shown
    this.liveSeq = 0; // the newest live edit: the path drawn is behind it until its seq is drawn
    this.seq = 0;
    this.latest = null; // newest edit: {seq, t}
    this.drawnSeq = 0;
    this.inflight = null;
    this.pending = false;
    this.sentThisTask = false; // a request went out in this task
    this.flushQueued = false; // the newest draft goes at the end of this task
    this.problemKey = null; // the items last reported in "problems" (sent on change only)
    this.result = null;
    this.error = null;
    this.latencies = []; // edit -> path drawn (ms), newest last; read by the tests too
    this.moves = []; // live edits (a drag's moves): {seq, t}
    this.draws = []; // planned paths on screen: {seq, t}; with `moves`, how far a drag's path trails
    this.provisionalDraws = []; // provisional lines on screen: {seq, t}
    this.legLatLngs = new Map();
    this.enabled = true;
    draft.addEventListener("change", (e) => {
      if (e.detail.saved) return; // the document did not change
      this.schedule(Boolean(e.detail.live), e.detail.item ?? null);
    });
    this.renderPanel();
  }

  /**
   * How far the path trailed the pointer during a drag (ms per move): for each move,
   * the time until a path of that move or a later one was on the screen.
   */
  dragTrail({ provisional = false } = {}) {
    const draws = provisional ? this.provisionalDraws : this.draws;
    return this.moves
      .map((m) => {
        const d = draws.find((x) => x.seq >= m.seq);
        return d ? d.t - m.t : null;
      })
      .filter((x) => x !== null);
  }

  /**
   * The provisional line of a live edit: straight from the item before the one being
   * moved, through it, to the item after (in flying order, the loop's first item after
   * the last). Not a plan: dashed, under a "provisional" label, gone when the planner's
   * path of this draft or a later one is drawn.
   */
  drawProvisional(seq, i) {
    const m = this.draft.mission;
    this.provisional.clearLayers();
    if (!m.items[i]) return this.clearProvisional();
    const at = (k) => [m.items[k].latitude_deg, m.items[k].longitude_deg];
    const loopTo = m.settings && m.settings.loop_to;
    const prev = i > 0 ? i - 1 : Number.isInteger(loopTo) && m.items.length > 1 ? m.items.length - 1 : null;
    const next = i + 1 < m.items.length ? i + 1 : Number.isInteger(loopTo) && loopTo !== i ? loopTo : null;
    const pts = [prev, i, next].filter((k) => k !== null).map(at);
    if (pts.length < 2) return this.clearProvisional();
    L.polyline(pts, { pane: "provisionalPane", className: "path-provisional", weight: 3, dashArray: "8 6", interactive: false }).addTo(this.provisional);
    this.provisionalSeq = seq;
    this.map.getContainer().classList.add("has-provisional");
    requestAnimationFrame(() => {
      if (this.provisionalSeq !== seq) return;
      this.provisionalDraws.push({ seq, t: performance.now() });
      if (this.provisionalDraws.length > 2000) this.provisionalDraws.shift();
    });
    return null;
  }

  /** Grey the planned path on screen (older than the draft) or show it as it is. */
  setBehind(behind) {
    for (const pane of ["pathPane", "chevronPane"]) this.map.getPane(pane).classList.toggle("behind", behind);
  }

  clearProvisional() {
    this.provisional.clearLayers();
    this.provisionalSeq = 0;
    this.map.getContainer().classList.remove("has-provisional");
    return null;
  }

  setVisible(visible) {
    if (visible) {
      this.group.addTo(this.map);
      this.provisional.addTo(this.map);
    } else {
      this.group.remove();
      this.provisional.remove();
    }
  }

  schedule(live = false, item = null) {
    this.latest = { seq: ++this.seq, t: performance.now(), live };
    if (live) {
      this.moves.push({ seq: this.latest.seq, t: this.latest.t });
      if (this.moves.length > 2000) this.moves.shift();
      if (item !== null) this.drawProvisional(this.latest.seq, item);
      // The path on screen is older than the pointer: greyed until the planner's is in.
      this.liveSeq = this.latest.seq;
      this.setBehind(true);
    }
    if (this.sentThisTask) {
      // A burst within one task (one event's handlers): one more request at its end.
      if (!this.flushQueued) {
        this.flushQueued = true;
        queueMicrotask(() => {
          this.flushQueued = false;
          this.send(this.latest.live);
        });
      }
      return;
    }
    this.sentThisTask = true;
    setTimeout(() => (this.sentThisTask = false), 0);
    this.send(live);
  }

  /** Why this draft cannot be planned yet (no request is sent), or null. */
  notPlannable(m) {
    if (!m.items.length) return "Click on the map to add a waypoint; the flyable path appears as you go.";
    return null;
  }

  async send(live) {
    if (this.inflight) {
      // A drag's request is left to finish even when the drag ends (the server plans it
      // anyway: an abort only loses its answer, a path near the final one); the final
      // draft goes when it returns. A discrete edit's request, stale, is aborted.
      if (live || this.inflight.edit.live) {
        this.pending = true;
        return;
      }
      this.inflight.controller.abort();
      this.inflight = null;
    }
    const edit = this.latest;
    if (!edit) return;
    const body = this.draft.body();
    const reason = this.notPlannable(body);
    if (reason) {
      this.group.clearLayers();
      this.clearProvisional();
      this.setBehind(false);
      this.result = null;
      this.error = null;
      this.hint = reason;
      this.drawnSeq = edit.seq;
      this.renderPanel();
      this.reportProblems([]);
      return;
    }
    this.hint = null;
    const controller = new AbortController();
    const flight = { controller, edit, t0: performance.now() };
    this.inflight = flight;
    this.panel.classList.add("busy");
    try {
      const dt = edit.live ? LIVE_SAMPLE_DT_S : SAMPLE_DT_S;
      const result = await api.post(`/api/missions/preview?dt_s=${dt}&fields=${SAMPLE_FIELDS}`, body, { signal: controller.signal });
      if (edit.seq < this.drawnSeq) return;
      this.drawnSeq = edit.seq;
      this.result = result;
      this.error = null;
      this.settings = body.settings;
      const tDraw = performance.now();
      const tResponse = tDraw;
      const drawn = drawPath(this.group, result, body.settings);
      if (edit.seq >= this.liveSeq) {
        this.clearProvisional();
        this.setBehind(false);
      }
      this.indexLegs(result, drawn.latlngs);
      this.renderPanel();
      this.dispatchEvent(new CustomEvent("result", { detail: { result, settings: body.settings, mission: body } }));
      const drawMs = performance.now() - tDraw;
      this.reportProblems([]);
      requestAnimationFrame(() => {
        const ms = performance.now() - edit.t;
        this.latencies.push({
          ms, // edit -> path on screen
          live: edit.live,
          plan_ms: result.plan_ms, // the server's planning
          request_ms: tResponse - flight.t0, // request sent -> answer parsed
          queue_ms: flight.t0 - edit.t, // edit -> request sent
          draw_ms: drawMs, // path, panel, profile
          frame_ms: performance.now() - tDraw - drawMs, // drawn -> the next frame
        });
        if (this.latencies.length > 500) this.latencies.shift();
        this.draws.push({ seq: edit.seq, t: performance.now() });
        if (this.draws.length > 2000) this.draws.shift();
        this.lastLatency = ms;
        const el = this.panel.querySelector("[data-fig=latency]");
        if (el) el.textContent = `${ms.toFixed(0)} ms`;
        this.dispatchEvent(new CustomEvent("drawn", { detail: { seq: edit.seq, ms } }));
      });
    } catch (err) {
      if (err.name === "AbortError") return;
      if (edit.seq < this.drawnSeq) return;
      this.drawnSeq = edit.seq;
      this.error = err;
      this.result = null;
      if (edit.seq >= this.liveSeq) {
        this.clearProvisional();
        this.setBehind(false);
      }
      this.group.eachLayer((layer) => layer.getElement && layer.getElement()?.classList.add("stale"));
      this.renderPanel();
      const items = (err.problems || []).map((p) => p.item).filter((i) => i !== null && i !== undefined);
      this.reportProblems(items);
      this.dispatchEvent(new CustomEvent("drawn", { detail: { seq: edit.seq, error: err.message } }));
    } finally {
      if (this.inflight === flight) this.inflight = null;
      if (!this.inflight) this.panel.classList.remove("busy");
      if (this.pending && !this.inflight) {
        this.pending = false;
        this.send(this.latest.live);
      }
    }
  }

  /** Tell the page which items the server named in problems, when that changes: the
   * item list and inspector are redrawn on it (an inspector field being typed in would
   * be replaced). */
  reportProblems(items) {
    const key = items.join(",");
    if (key === this.problemKey) return;
    this.problemKey = key;
    this.dispatchEvent(new CustomEvent("problems", { detail: items }));
  }

  indexLegs(result, latlngs) {
    this.legLatLngs = new Map();
    const s = result.samples;
    if (!s || !latlngs) return;
    s.leg.forEach((legIndex, i) => {
      if (!this.legLatLngs.has(legIndex)) this.legLatLngs.set(legIndex, []);
      this.legLatLngs.get(legIndex).push(latlngs[i]);
    });
  }

  focusLeg(legIndex) {
    const pts = this.legLatLngs.get(legIndex);
    if (pts && pts.length) this.map.fitBounds(L.latLngBounds(pts), { padding: [80, 80], maxZoom: 19 });
    for (const row of this.panel.querySelectorAll("tr[data-leg]")) row.classList.toggle("focus", Number(row.dataset.leg) === legIndex);
  }

  renderPanel() {
    const p = this.panel;
    fill(p);
    add(p, h("h2", { class: "panel-title" }, "Flyable path", h("span", { class: "spinner", "aria-hidden": "true" })));
    if (this.hint) {
      add(p, h("div", { class: "verdict verdict-idle" }, this.hint));
      return;
    }
    if (this.error) {
      const problems = this.error.problems || [];
      add(p,
        h("div", { class: "verdict verdict-error", "data-verdict": "error" }, h("strong", {}, "Cannot plan this mission"),
          h("div", {}, problems.length ? `${problems.length} problem${problems.length > 1 ? "s" : ""}:` : this.error.message)),
        problems.length
          ? h("ul", { class: "problems" }, problems.map((pr) =>
              h("li", { onclick: () => pr.item !== null && this.draft.select(pr.item), class: pr.item !== null ? "clickable" : "" }, problemText(pr))))
          : null,
      );
      return;
    }
    const r = this.result;
    if (!r) {
      add(p, h("div", { class: "verdict verdict-idle" }, "Planning…"));
      return;
    }
    const rep = r.report;
    const s = this.settings || this.draft.mission.settings;
    const mission = this.draft.mission;
    const kappaBank = kappaOfBank(s.bank_limit_deg, turnSpeedMS(s));
    const violations = allViolations(r, s);
    const gradients = legGradients(r, s);
    const limits = climbLimits(s);
    const badLegs = [...new Set(violations.map((v) => v.leg))];
    const kinds = [...new Set(violations.map((v) => ({ kappa: "too tight", bank: "too much bank", climb: "too steep a climb", descent: "too steep a descent" })[v.kind] || v.kind))];
    add(p,
      violations.length
        ? h("div", { class: "verdict verdict-bad", "data-verdict": "bad" },
            h("strong", {}, `Not flyable as planned: ${violations.length} violation${violations.length > 1 ? "s" : ""}`),
            h("div", {}, `${kinds.join(", ")} on leg${badLegs.length > 1 ? "s" : ""} ${badLegs.join(", ")} (red on the map)`))
        : h("div", { class: "verdict verdict-ok", "data-verdict": "ok" }, h("strong", {}, "Flyable"),
            h("div", {}, `within ${s.bank_limit_deg}° bank, κ ≤ ${s.kappa_max} 1/m, climb ≤ ${limits.climb_deg}°`)),
    );
    const minRadius = rep.max_abs_kappa > 0 ? 1 / rep.max_abs_kappa : Infinity;
    const fig = (label, value, key, extra = "") =>
      h("div", { class: `figure ${extra}` }, h("div", { class: "figure-label" }, label), h("div", { class: "figure-value", dataset: { fig: key } }, value));
    const maxClimb = Math.max(0, ...[...gradients.values()].map((g) => Math.max(g.climb_deg, g.descent_deg)));
    add(p,
      h("div", { class: "figures" },
        fig("Length (one lap)", fmtLength(rep.length_m), "length"),
        fig("Duration", fmtDuration(rep.duration_s), "duration"),
        fig("Max bank", `${fmt(rep.max_bank_deg, 1)}° / ${s.bank_limit_deg}°`, "bank", rep.max_bank_deg > s.bank_limit_deg ? "bad" : ""),
        fig("Min radius", Number.isFinite(minRadius) ? `${minRadius.toFixed(1)} m` : "straight", "radius", rep.max_abs_kappa > kappaBank ? "bad" : ""),
        fig("Steepest", `${fmt(maxClimb, 1)}° / ${limits.climb_deg}°`, "climb", violations.some((v) => v.kind === "climb" || v.kind === "descent") ? "bad" : ""),
        fig("Solve time", `${fmt(rep.solve_ms, 1)} ms`, "solve"),
        fig("Preview", this.lastLatency ? `${this.lastLatency.toFixed(0)} ms` : "—", "latency"),
      ),
    );
    const rows = rep.legs.flatMap((leg) => {
      const bad = violations.filter((v) => v.leg === leg.index);
      const g = gradients.get(leg.index);
      const reasons = bad.map((v) =>
        v.kind === "kappa"
          ? `κ up to ${fmt(leg.max_abs_kappa, 3)} 1/m > κ max ${s.kappa_max} (radius ${fmt(1 / leg.max_abs_kappa, 1)} m < ${fmt(1 / s.kappa_max, 0)} m)${(leg.solver_status || leg.status) === "solved" ? "; the solver said solved" : ""}`
          : v.kind === "bank"
            ? `bank up to ${fmt(leg.max_bank_deg, 0)}° > ${s.bank_limit_deg}°`
            : v.kind === "climb"
              ? `climbs at ${fmt(g && g.climb_deg, 1)}° > ${limits.climb_deg}°`
              : `descends at ${fmt(g && g.descent_deg, 1)}° > ${limits.descent_deg}°`,
      );
      const heading = leg.kind === "loiter"
        ? `${leg.clockwise ? "↻" : "↺"} ${fmt(leg.radius_m, 0)} m`
        : g ? `${compass(g.heading_in_deg)}→${compass(g.heading_out_deg)}` : "—";
      const gradient = g ? `${g.mean_deg >= 0 ? "+" : ""}${fmt(g.mean_deg, 1)}°` : "—";
      const row = h(
        "tr",
        { class: bad.length ? "bad" : "", dataset: { leg: String(leg.index) }, onclick: () => this.focusLeg(leg.index), title: "Show this leg" },
        h("td", { class: "num" }, leg.index),
        h("td", { class: "leg-name" }, legLabel(leg, mission)),
        h("td", { class: "num" }, fmtLength(leg.length_m)),
        h("td", { class: "num" }, fmtDuration(leg.duration_s)),
        h("td", { class: "num" }, heading),
        h("td", { class: "num", title: g ? `steepest: ${fmt(g.climb_deg, 1)}° up, ${fmt(g.descent_deg, 1)}° down` : "" }, gradient),
        h("td", { class: "leg-status", title: `bank up to ${fmt(leg.max_bank_deg, 0)}°` }, bad.length ? "✗" : leg.status && leg.status !== "solved" ? leg.status : "✓"),
      );
      if (!bad.length) return [row];
      return [row, h("tr", { class: "bad-detail", dataset: { leg: String(leg.index) }, onclick: () => this.focusLeg(leg.index) },
        h("td", {}), h("td", { colspan: 6 }, reasons.join(" · ")))];
    });
    add(p,
      h("div", { class: "legs-wrap" }, h("table", { class: "legs" },
        h("thead", {}, h("tr", {}, ["#", "leg", "length", "time", "heading", "grade", ""].map((t) => h("th", {}, t)))),
        h("tbody", {}, rows))),
      h("div", { class: "legend" },
        h("span", {}, h("span", { class: "swatch", style: `background:${PATH_COLOURS.ok}` }), "within limits"),
        h("span", {}, h("span", { class: "swatch", style: `background:${PATH_COLOURS.near}` }), `≥ ${NEAR_RATIO * 100} % of a limit`),
        h("span", {}, h("span", { class: "swatch", style: `background:${PATH_COLOURS.over}` }), "over a limit"),
        h("span", {}, h("span", { class: "swatch halo" }), "leg in violation")),
    );
  }
}
