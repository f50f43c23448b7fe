// Flight history: every flight with its metrics, plots and logs.

import { api } from "./api.js";
import { $, fill, fmt, fmtDuration, fmtTime, h, toast } from "./ui.js";

// The fields of a flight (GET /api/flights, the server's FlightOut) this page reads; a
// test checks each against the OpenAPI document. `metrics` is the flight report, whose
// keys the report defines (a missing one shows as "—").
export const FLIGHT_READS = [
  "id",
  "mission_name",
  "mission_revision",
  "vehicle",
  "simulated",
  "state",
  "error",
  "speed",
  "created_at",
  "started_at",
  "ended_at",
  "metrics",
  "files",
  "files.kind",
  "files.name",
  "files.url",
];

function shortTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit" });
}

const DEG = 180 / Math.PI;

function rollRange(m) {
  if (!m || !Number.isFinite(m.roll_min_rad) || !Number.isFinite(m.roll_max_rad)) return "—";
  return `${(m.roll_min_rad * DEG).toFixed(0)}° … ${(m.roll_max_rad * DEG).toFixed(0)}°`;
}

// Downloads of a flight, by the kind of file the server lists.
const LOG_LABELS = { log: "Flight log", replans: "Replans log", events: "Events log", tlog: "MAVLink log", meta: "Log metadata" };

const METRIC_ROWS = [
  ["RMSE position", (m) => fmt(m.rmse_pos_m, 3, "m")],
  ["RMSE velocity", (m) => fmt(m.rmse_vel_m_s, 3, "m/s")],
  ["RMSE position (timetable)", (m) => fmt(m.rmse_pos_timetable_m, 3, "m")],
  ["Roll range", rollRange],
  // How long the bank ran out (a turn planned too tight for the wind); flights from
  // before the figure have none.
  ["Past the bank limit", (m) => (Number.isFinite(m.over_bank_fraction) ? `${(100 * m.over_bank_fraction).toFixed(1)} % of the flight` : "—")],
  ["Min airspeed", (m) => fmt(m.airspeed_min_m_s, 2, "m/s")],
  // The runner measures |κ| on the legs through waypoints only: a flight that flew none
  // (a hold, a join, loiters) has no figure, which is not a curvature of zero.
  ["Max |κ| on waypoint legs", (m) => (m.max_abs_kappa_ref > 0 ? `${fmt(m.max_abs_kappa_ref, 4, "1/m")}${Number.isFinite(m.kappa_max) ? ` (κ max ${m.kappa_max})` : ""}` : "— (no leg through waypoints flown)")],
  ["… with joins to loiters", (m) => (m.max_abs_kappa_ref_with_joins > 0 ? fmt(m.max_abs_kappa_ref_with_joins, 4, "1/m") : "—")],
  ["Solve time mean / p95", (m) => `${fmt(m.t_opt_mean_ms, 2)} / ${fmt(m.t_opt_p95_ms, 2)} ms`],
  ["Replans", (m) => (m.replans ? Object.entries(m.replans).map(([k, v]) => `${v} ${k}`).join(", ") : "—")],
  ["Flight time", (m) => fmtDuration(m.flight_time_s)],
  ["Real-time factor", (m) => fmt(m.realtime_factor, 1, "×")],
  ["Laps completed", (m) => (m.laps_completed ?? "—")],
  ["Late ticks", (m) => (Number.isFinite(m.ticks) ? `${m.late_ticks} of ${m.ticks}` : "—")],
];

export class HistoryView {
  constructor() {
    this.flights = [];
    this.selected = null;
    $("#btn-history-refresh").addEventListener("click", () => this.refresh());
  }

  async refresh() {
    try {
      this.flights = (await api.get("/api/flights")).slice().sort((a, b) => b.id - a.id);
    } catch (err) {
      toast(`Flights could not be listed: ${err.message}`, "error");
    }
    this.renderTable();
    if (this.selected === null && this.flights.length) this.selected = this.flights[0].id;
    this.renderDetail();
  }

  renderTable() {
    const head = ["#", "mission", "vehicle", "state", "started", "flown", "RMSE pos", "RMSE vel", "roll", "solve"];
    const rows = this.flights.map((f) => {
      const m = f.metrics || {};
      return h(
        "tr",
        {
          class: f.id === this.selected ? "selected" : "",
          dataset: { id: String(f.id) },
          onclick: () => {
            this.selected = f.id;
            this.renderTable();
            this.renderDetail();
          },
        },
        h("td", { class: "num" }, f.id),
        h("td", { class: "mission-cell" }, f.mission_name, h("span", { class: "muted" }, ` r${f.mission_revision ?? "?"}`)),
        h("td", {}, f.vehicle, f.simulated ? "" : h("span", { class: "badge badge-real" }, "real")),
        // The status and, on hover, its one-line reason (why it crashed, diverged, ...).
        h("td", {}, h("span", { class: `state state-${f.state}`, title: f.error || "" }, f.state)),
        h("td", { title: fmtTime(f.started_at || f.created_at) }, shortTime(f.started_at || f.created_at)),
        h("td", { class: "num" }, fmtDuration(m.flight_time_s)),
        h("td", { class: "num" }, fmt(m.rmse_pos_m, 3, "m")),
        h("td", { class: "num" }, fmt(m.rmse_vel_m_s, 3, "m/s")),
        h("td", { class: "num" }, rollRange(m)),
        h("td", { class: "num" }, fmt(m.t_opt_mean_ms, 2, "ms")),
      );
    });
    fill($("#flights-table"),
      h("thead", {}, h("tr", {}, head.map((t) => h("th", {}, t)))),
      h("tbody", {}, rows.length ? rows : h("tr", {}, h("td", { colspan: head.length, class: "empty-note" }, "No flights yet. Fly a mission from the Fly view."))),
    );
  }

  renderDetail() {
    const root = $("#flight-detail");
    const f = this.flights.find((x) => x.id === this.selected);
    if (!f) {
      fill(root, h("div", { class: "empty-note" }, "Select a flight."));
      return;
    }
    const m = f.metrics || {};
    // The flight log first, then the others in LOG_LABELS order (files are filed as they
    // are written, and the events file is written before the logs are closed).
    const order = Object.keys(LOG_LABELS);
    const rank = (x) => (order.includes(x.kind) ? order.indexOf(x.kind) : order.length);
    const logs = f.files.filter((x) => x.kind !== "plot").sort((a, b) => rank(a) - rank(b));
    const plots = f.files.filter((x) => x.kind === "plot");
    fill(root,
      h("div", { class: "card-head" }, h("h2", {}, `Flight ${f.id}: ${f.mission_name}`), h("span", { class: `state state-${f.state}` }, f.state)),
      f.error ? h("div", { class: "error-box" }, f.error) : null,
      h("div", { class: "muted" }, `${f.vehicle}${f.speed ? ` at ${f.speed}×` : ""} · ${fmtTime(f.started_at)} → ${fmtTime(f.ended_at)}`),
      f.metrics
        ? h("dl", { class: "metrics" }, METRIC_ROWS.flatMap(([k, get]) => [h("dt", {}, k), h("dd", {}, String(get(m)))]))
        : h("div", { class: "empty-note" }, "No metrics (the flight did not get far enough)."),
      h("div", { class: "downloads" },
        logs.map((x) => h("a", { class: "btn btn-small", href: x.url, download: x.name }, `⤓ ${LOG_LABELS[x.kind] || x.kind} (${x.name})`)),
        // Maps of the flight (mission, reference flown, track) for a GIS or Google Earth.
        ["geojson", "kml"].map((fmt) => h("a", { class: "btn btn-small", href: `/api/flights/${f.id}/export?format=${fmt}`, download: `flight-${f.id}.${fmt}` }, `⤓ Track (${fmt === "kml" ? "KML" : "GeoJSON"})`))),
      h("div", { class: "plots" },
        plots.map((x) =>
          h("figure", {},
            h("a", { href: x.url, target: "_blank", rel: "noopener" }, h("img", { src: x.url, alt: x.name, loading: "lazy" })),
            h("figcaption", {}, x.name.replace(/\.png$/, ""))))),
    );
  }
}
