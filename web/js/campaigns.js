// Campaigns: grids of simulated flights of a stored mission (docs/campaigns.md).
//
// Start one (axes as comma lists), watch its progress, see its polar plots and worst
// flights, and open any of them in History (the server flies it again, same seed, with
// its log and plots). The view builds its own DOM inside #campaigns-view.

import { api, problemText } from "./api.js";
import { $, fill, fmt, fmtDuration, h, toast } from "./ui.js";

// The fields of a campaign (GET /api/campaigns/{id}, the server's CampaignOut) this view
// reads; a test checks each against the OpenAPI document.
export const CAMPAIGN_READS = [
  "id", "name", "state", "total", "done", "by_status", "flights_per_s", "eta_s", "error",
  "summary", "plots",
];

const POLL_MS = 1000;
const DEG = 180 / Math.PI;

function numbers(text) {
  return String(text).split(",").map((s) => s.trim()).filter(Boolean).map(Number);
}

function words(text) {
  return String(text).split(",").map((s) => s.trim()).filter(Boolean);
}

function field(label, input, unit = "") {
  return h("label", { class: "field" }, h("span", { class: "field-label" }, label), input, unit ? h("span", { class: "unit" }, unit) : null);
}

/** A status's badge: completed and refused (never in the air) have their own. */
function stateClass(status) {
  return status === "completed" || status === "refused" ? status : "failed";
}

/** The grid's combinations that cannot be flown, one line per reason. */
function refusedList(refused) {
  return h("div", { class: "campaign-refused", id: "campaign-refused" },
    h("h3", {}, "Refused, not flown"),
    h("ul", {}, refused.map((r) => h("li", {},
      h("span", { class: "num" }, `${r.flights} × `), r.reason, " ",
      h("code", { class: "muted" }, r.fly_command)))));
}

export class CampaignsView {
  /** `openFlight(id)` shows a flight of History. */
  constructor({ openFlight }) {
    this.openFlight = openFlight;
    this.campaigns = [];
    this.selected = null;
    this.visible = false;
    this.timer = null;
    this.root = $("#campaigns-view");
    this.build();
  }

  build() {
    this.form = {
      mission: h("select", { name: "mission_id" }),
      speeds: h("input", { type: "text", value: "0,2,4,6,8" }),
      froms: h("input", { type: "text", value: "0,45,90,135,180,225,270,315" }),
      turbulence: h("input", { type: "text", value: "none,light,moderate" }),
      seeds: h("input", { class: "num", type: "text", inputmode: "numeric", value: "2", min: "1", max: "100" }),
      controllers: h("input", { type: "text", value: "path" }),
      aircraft: h("input", { type: "text", value: "bixler3", list: "campaign-airframes" }),
      airframes: h("datalist", { id: "campaign-airframes" }),
      fieldAlts: h("input", { type: "text", value: "", placeholder: "the mission's" }),
      vehicle: h("select", {}, h("option", { value: "jsbsim" }, "JSBSim"), h("option", { value: "pointmass" }, "Point mass")),
      laps: h("input", { class: "num", type: "text", inputmode: "numeric", value: "1", min: "1", max: "100" }),
      workers: h("input", { class: "num", type: "text", inputmode: "numeric", value: "1", min: "1", max: "64" }),
    };
    this.errorBox = h("div", { class: "error-box", role: "alert", hidden: true });
    this.list = h("table", { class: "flights", id: "campaigns-table" });
    this.detail = h("div", { class: "card campaign-detail", id: "campaign-detail" });
    const f = this.form;
    fill(this.root,
      h("div", { class: "card campaign-start" },
        h("div", { class: "card-head" }, h("h2", {}, "New campaign")),
        h("p", { class: "muted" }, "Simulated flights only, at low priority: a live flight keeps its rate."),
        h("form", { class: "settings", onsubmit: (e) => { e.preventDefault(); this.start(); } },
          field("Mission", f.mission),
          field("Wind speeds", f.speeds, "m/s"),
          field("Wind from", f.froms, "°"),
          field("Turbulence", f.turbulence),
          field("Seeds", f.seeds),
          field("Controller", f.controllers, "path,time"),
          field("Aircraft", f.aircraft),
          f.airframes,
          field("Field altitudes", f.fieldAlts, "m AMSL"),
          field("Vehicle", f.vehicle),
          field("Laps", f.laps),
          field("Workers", f.workers),
          this.errorBox,
          h("button", { class: "btn btn-primary", type: "submit", id: "btn-campaign-start" }, "Start campaign"))),
      h("div", { class: "card campaign-list" },
        h("div", { class: "card-head" }, h("h2", {}, "Campaigns"), h("button", { class: "btn btn-small", onclick: () => this.refresh() }, "Refresh")),
        this.list),
      this.detail,
    );
  }

  async show(visible) {
    this.visible = visible;
    clearInterval(this.timer);
    this.timer = null;
    if (!visible) return;
    await this.loadMissions();
    await this.loadAirframes();
    await this.refresh();
    this.timer = setInterval(() => this.poll(), POLL_MS);
  }

  async loadMissions() {
    try {
      const missions = await api.get("/api/missions");
      const current = this.form.mission.value;
      fill(this.form.mission, missions.map((m) => h("option", { value: String(m.id) }, m.name)));
      if (current) this.form.mission.value = current;
    } catch (err) {
      toast(`Missions could not be listed: ${err.message}`, "error");
    }
  }

  async loadAirframes() {
    // Built-in and stored profiles, offered in the aircraft field (a comma list).
    try {
      const airframes = await api.get("/api/airframes");
      fill(this.form.airframes, airframes.map((a) => h("option", { value: a.name }, a.description || a.name)));
    } catch (err) {
      toast(`Airframes could not be listed: ${err.message}`, "error");
    }
  }

  body() {
    const f = this.form;
    return {
      mission_id: Number(f.mission.value),
      wind_speeds_m_s: numbers(f.speeds.value),
      wind_from_deg: numbers(f.froms.value),
      turbulence: words(f.turbulence.value),
      seeds: Number(f.seeds.value),
      controllers: words(f.controllers.value),
      aircraft: words(f.aircraft.value),
      field_alts_m: numbers(f.fieldAlts.value),
      vehicle: f.vehicle.value,
      laps: Number(f.laps.value),
      workers: Number(f.workers.value),
    };
  }

  async start() {
    this.errorBox.hidden = true;
    try {
      const c = await api.post("/api/campaigns", this.body());
      this.selected = c.id;
      toast(`Campaign ${c.id}: ${c.total} flights`);
      await this.refresh();
    } catch (err) {
      this.errorBox.hidden = false;
      this.errorBox.textContent = err.problems.length ? err.problems.map(problemText).join("; ") : err.message;
    }
  }

  async poll() {
    if (!this.visible) return;
    const live = this.campaigns.some((c) => c.state === "running" || c.state === "stopping");
    if (live) await this.refresh();
  }

  async refresh() {
    try {
      this.campaigns = (await api.get("/api/campaigns")).slice().sort((a, b) => b.id - a.id);
    } catch (err) {
      toast(`Campaigns could not be listed: ${err.message}`, "error");
      return;
    }
    if (this.selected === null && this.campaigns.length) this.selected = this.campaigns[0].id;
    this.renderList();
    await this.renderDetail();
  }

  renderList() {
    const head = ["#", "name", "state", "flights", "flights/s", "ETA"];
    const rows = this.campaigns.map((c) =>
      h("tr", {
        class: c.id === this.selected ? "selected" : "",
        dataset: { id: String(c.id) },
        onclick: () => { this.selected = c.id; this.renderList(); this.renderDetail(); },
      },
      h("td", { class: "num" }, c.id),
      h("td", {}, c.name),
      h("td", {}, h("span", { class: `state state-${c.state}` }, c.state)),
      h("td", { class: "num" }, `${c.done} / ${c.total}`),
      // A rate is of flights being flown: none once it has stopped.
      h("td", { class: "num" }, c.state === "running" || c.state === "stopping" ? fmt(c.flights_per_s, 2) : "—"),
      h("td", { class: "num" }, c.eta_s === null ? "—" : fmtDuration(c.eta_s))));
    fill(this.list,
      h("thead", {}, h("tr", {}, head.map((t) => h("th", {}, t)))),
      h("tbody", {}, rows.length ? rows : h("tr", {}, h("td", { colspan: head.length, class: "empty-note" }, "No campaigns yet."))));
  }

  async renderDetail() {
    const id = this.selected;
    if (id === null) {
      fill(this.detail, h("div", { class: "empty-note" }, "Start a campaign, or select one."));
      return;
    }
    let c;
    try {
      c = await api.get(`/api/campaigns/${id}`);
    } catch (err) {
      fill(this.detail, h("div", { class: "error-box" }, err.message));
      return;
    }
    if (id !== this.selected) return;
    const running = c.state === "running" || c.state === "stopping";
    const pct = c.total ? (100 * c.done) / c.total : 0;
    const counts = Object.entries(c.by_status).map(([k, v]) => h("span", { class: `state state-${stateClass(k)}` }, `${v} ${k}`));
    const s = c.summary;
    fill(this.detail,
      h("div", { class: "card-head" }, h("h2", {}, `Campaign ${c.id}: ${c.name}`), h("span", { class: `state state-${c.state}` }, c.state)),
      c.error ? h("div", { class: "error-box" }, c.error) : null,
      h("div", { class: "campaign-progress" },
        h("progress", { max: "100", value: String(pct) }),
        h("span", { class: "num" }, ` ${c.done} / ${c.total} flights`),
        running ? h("span", { class: "muted" }, ` · ${fmt(c.flights_per_s, 2)} flights/s · ETA ${c.eta_s === null ? "—" : fmtDuration(c.eta_s)}`) : null),
      h("div", { class: "campaign-counts" }, counts),
      h("div", { class: "head-actions" },
        running && c.state !== "stopping" ? h("button", { class: "btn btn-small", onclick: () => this.act(c.id, "stop") }, "Stop") : null,
        c.state === "stopped" ? h("button", { class: "btn btn-small", onclick: () => this.act(c.id, "resume") }, "Resume") : null),
      s ? h("div", { class: "plots" }, c.plots.map((name) => {
        const url = `/api/campaigns/${c.id}/plots/${encodeURIComponent(name)}`;
        return h("figure", {}, h("a", { href: url, target: "_blank", rel: "noopener" }, h("img", { src: url, alt: name, loading: "lazy" })), h("figcaption", {}, name.replace(/\.png$/, "")));
      })) : null,
      s && s.refused && s.refused.length ? refusedList(s.refused) : null,
      s ? this.worstTable(c.id, s.worst) : null,
    );
  }

  worstTable(campaignId, worst) {
    const head = ["status", "RMSE", "wind", "turbulence", "seed", "aircraft", "field", "roll", "reason", ""];
    return h("div", { class: "campaign-worst" },
      h("h3", {}, "Worst flights"),
      h("table", { class: "flights", id: "campaign-worst" },
        h("thead", {}, h("tr", {}, head.map((t) => h("th", {}, t)))),
        h("tbody", {}, worst.map((w) =>
          h("tr", { dataset: { flight: w.flight_id } },
            h("td", {}, h("span", { class: `state state-${stateClass(w.status)}` }, w.status)),
            h("td", { class: "num" }, fmt(w.rmse_pos_m, 2, "m")),
            h("td", { class: "num" }, `${w.wind_speed_m_s} m/s from ${w.wind_from_deg}°`),
            h("td", {}, w.turbulence),
            h("td", { class: "num" }, w.seed),
            h("td", {}, w.aircraft),
            h("td", { class: "num" }, w.field_alt_m === null || w.field_alt_m === undefined ? "mission's" : `${w.field_alt_m} m`),
            h("td", { class: "num" }, Number.isFinite(w.roll_min_rad) ? `${(w.roll_min_rad * DEG).toFixed(0)}° … ${(w.roll_max_rad * DEG).toFixed(0)}°` : "—"),
            h("td", { class: "reason", title: w.reason }, w.reason ? w.reason.slice(0, 60) : ""),
            h("td", {},
              h("button", { class: "btn btn-small", title: w.fly_command, onclick: () => this.openInHistory(campaignId, w.flight_id) }, "Open in History")))))),
      h("p", { class: "muted" }, "Each row flies again with the command in its button's tooltip, e.g. ", h("code", {}, worst.length ? worst[0].fly_command : "")));
  }

  async act(id, action) {
    try {
      await api.post(`/api/campaigns/${id}/${action}`);
      await this.refresh();
    } catch (err) {
      toast(err.message, "error");
    }
  }

  async openInHistory(campaignId, flightId) {
    try {
      const flight = await api.post(`/api/campaigns/${campaignId}/flights/${flightId}/history`);
      toast(`Flying it again as flight ${flight.id}`);
      this.openFlight(flight.id);
    } catch (err) {
      toast(err.message, "error");
    }
  }
}
