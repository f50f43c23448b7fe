// The fly view: vehicle choice and status, flight start/pause/resume/abort, the
// aircraft and its trail on the map, the flown mission's planned path, the 3D view.
//
// Positions arrive in ENU metres around the flown mission's home; geo.js turns them
// into latitude and longitude for the map. Telemetry older than a second is
// drawn as stale (grey, with its age counting up), older than five seconds as lost.

import { api } from "./api.js";
import { tangentPlane } from "./geo.js";
import { drawPath } from "./preview.js";
import { $, dialog, fill, fmt, h, toast } from "./ui.js";

const L = window.L;
const STALE_S = 1.0;
const LOST_S = 5.0;
const TRAIL_POINTS = 6000;
const ACTIVE = new Set(["starting", "flying", "paused"]);
const PLANE_SVG =
  '<svg viewBox="-16 -16 32 32" width="34" height="34"><path d="M0,-14 L2,-5 L13,1 L13,4 L2,1 L1.5,9 L5,12 L5,14 L0,12.5 L-5,14 L-5,12 L-1.5,9 L-2,1 L-13,4 L-13,1 L-2,-5 Z"/></svg>';

export class FlyView {
  constructor({ mapView, draft, telemetry, library, serverInfo }) {
    this.mapView = mapView;
    this.map = mapView.map;
    this.draft = draft;
    this.telemetry = telemetry;
    this.library = library;
    this.serverInfo = serverInfo;
    this.visible = false;
    this.backends = [];
    this.vehicle = null; // last /api/vehicle/status
    this.flight = null; // last known flight (from status and REST)
    this.flightHome = null;
    this.flightMissionKey = null;
    this.replans = { count: 0, last: null };
    this.connectError = "";
    this.map.createPane("aircraftPane").style.zIndex = 660;
    this.group = L.layerGroup(); // planned path and items of the flown (or to-be-flown) mission
    this.trailLayer = L.polyline([], { className: "trail", weight: 3, interactive: false, pane: "aircraftPane" });
    this.refMarker = L.circleMarker([0, 0], { radius: 4, className: "ref-dot", pane: "aircraftPane", interactive: false });
    this.aircraft = L.marker([0, 0], {
      pane: "aircraftPane",
      keyboard: false,
      interactive: false,
      icon: L.divIcon({
        className: "gcs-icon aircraft",
        html: `<div class="plane">${PLANE_SVG}</div><div class="plane-tag"></div>`,
        iconSize: [34, 34],
        iconAnchor: [17, 17],
      }),
    });
    this.trail = [];
    this.trailDirty = false;
    this.bind();
    telemetry.addEventListener("state", (e) => this.onState(e.detail));
    telemetry.addEventListener("status", (e) => this.onStatus(e.detail));
    telemetry.addEventListener("replan", (e) => this.onReplan(e.detail));
    telemetry.addEventListener("flight", (e) => this.onFlightEvent(e.detail));
    setInterval(() => this.tick(), 250);
    setInterval(() => this.visible && this.pollVehicle(), 1000);
    this.loadBackends();
    this.pollVehicle();
  }

  bind() {
    // The operator's choice stands until connected: the status polls must not undo it.
    $("#backend-select").addEventListener("change", () => {
      this.choosing = true;
      this.showConnectionField();
    });
    $("#connection-input").addEventListener("input", () => (this.choosing = true));
    $("#btn-connect").addEventListener("click", () => this.connect());
    $("#btn-start").addEventListener("click", () => this.start());
    $("#btn-pause").addEventListener("click", () => this.command("pause"));
    $("#btn-resume").addEventListener("click", () => this.resume());
    $("#btn-abort").addEventListener("click", () => this.command("abort"));
    this.draft.addEventListener("change", () => this.visible && this.renderMission());
  }

  show(visible) {
    this.visible = visible;
    for (const layer of [this.group, this.trailLayer, this.refMarker, this.aircraft]) {
      if (visible && layer !== this.aircraft && layer !== this.refMarker) layer.addTo(this.map);
      else if (!visible) layer.remove();
    }
    if (visible) {
      if (!this.serverInfo.scene_url) {
        $("#scene-frame").hidden = true;
        $("#scene-off").hidden = false;
      }
      this.fitPending = true;
      this.drawnKey = null; // draw (and fit) again: the map is narrower in this view
      this.pollVehicle();
      this.refreshFlight();
      this.renderMission();
      this.showMissionIn3d();
    }
  }

  // ----------------------------------------------------------------- vehicle
  // The kinds of vehicle, their labels and whether they need a connection string are
  // the server's (GET /api/vehicle/backends, from its registry): none is named here.
  async loadBackends() {
    try {
      this.backends = await api.get("/api/vehicle/backends");
    } catch (err) {
      this.backends = [];
      this.showError("#vehicle-error", err.message);
    }
    fill($("#backend-select"),
      ...this.backends.map((b) => h("option", { value: b.id, title: b.description }, b.label || b.id)),
    );
    this.syncBackendSelect();
  }

  backendOf(id) {
    return this.backends.find((b) => b.id === id);
  }

  syncBackendSelect() {
    const v = this.vehicle;
    if (!v || !v.backend || !this.backends.length) return;
    if (!this.choosing) {
      $("#backend-select").value = v.backend;
      const b = this.backendOf(v.backend);
      // A spec is NAME:CONNECTION for a kind that needs a connection.
      if (b && b.needs_connection && v.spec) $("#connection-input").value = v.spec.slice(v.backend.length + 1);
    }
    this.showConnectionField();
  }

  showConnectionField() {
    const b = this.backendOf($("#backend-select").value);
    const needs = Boolean(b && b.needs_connection);
    $("#connection-field").hidden = !needs;
    if (needs && !$("#connection-input").value) $("#connection-input").placeholder = b.example || "";
  }

  async connect() {
    const backend = $("#backend-select").value;
    const body = { backend };
    const b = this.backendOf(backend);
    if (b && b.needs_connection) body.connection = $("#connection-input").value.trim() || $("#connection-input").placeholder;
    const button = $("#btn-connect");
    button.disabled = true;
    button.textContent = "Connecting…";
    this.connectError = "";
    try {
      this.vehicle = await api.post("/api/vehicle/connect", body);
      this.choosing = false;
      toast(`Vehicle: ${this.vehicle.spec}`, "ok");
    } catch (err) {
      // Kept until the next attempt: the status polls must not wipe it.
      this.connectError = `Not connected: ${err.message}`;
    } finally {
      button.disabled = false;
      button.textContent = "Connect";
      this.renderVehicle();
    }
  }

  async pollVehicle() {
    try {
      this.vehicle = await api.get("/api/vehicle/status");
      this.vehicleAt = performance.now();
    } catch {
      // the telemetry banner says the server is away
    }
    this.syncBackendSelect();
    this.renderVehicle();
  }

  // ------------------------------------------------------------------ flight
  async refreshFlight() {
    try {
      const current = await api.get("/api/flights/current");
      if (current) this.setFlight(current);
      else if (this.flight && ACTIVE.has(this.flight.state)) this.setFlight(await api.get(`/api/flights/${this.flight.id}`));
    } catch {
      // shown through the telemetry state
    }
    this.renderControls();
  }

  setFlight(flight) {
    const isNew = !this.flight || this.flight.id !== flight.id;
    this.flight = { ...(this.flight && !isNew ? this.flight : {}), ...flight };
    if (isNew) {
      this.trail = [];
      this.trailLayer.setLatLngs([]);
      this.replans = { count: 0, last: null };
      this.loadFlightMission(flight.id);
    }
    this.renderControls();
  }

  async loadFlightMission(id) {
    try {
      const rev = await api.get(`/api/flights/${id}/mission`);
      this.flightHome = rev.mission.home;
      this.flownMission = rev.mission;
      this.flightMissionKey = `${this.flight.mission_id}/${this.flight.mission_revision}`;
      this.renderMission();
    } catch (err) {
      toast(`The flown mission could not be read: ${err.message}`, "error");
    }
  }

  /** The mission on the map: the one in the air, else the open one as saved. */
  async renderMission() {
    if (!this.visible) return;
    const flying = this.flight && ACTIVE.has(this.flight.state);
    const mission = flying && this.flownMission ? this.flownMission : this.draft.id !== null ? this.draft.body() : null;
    const box = $("#fly-mission");
    const d = this.draft;
    fill(box,
      flying
        ? h("div", {}, h("span", { class: "muted" }, "Flying "), h("strong", {}, this.flight.mission_name), h("span", { class: "muted" }, ` r${this.flight.mission_revision}`))
        : d.id === null
          ? h("div", { class: "warn" }, "Save the open mission to fly it.")
          : h("div", {}, h("span", { class: "muted" }, "Mission "), h("strong", {}, d.mission.name), h("span", { class: "muted" }, ` r${d.revision}`),
              d.dirty ? h("div", { class: "warn" }, "Unsaved changes: the saved revision flies. Save to fly them.") : null),
    );
    const key = mission ? JSON.stringify(mission) : "";
    if (key === this.drawnKey) return;
    this.drawnKey = key;
    this.group.clearLayers();
    if (!mission || !mission.items.length) return;
    const bounds = L.latLngBounds([[mission.home.latitude_deg, mission.home.longitude_deg]]);
    mission.items.forEach((it, i) => {
      const at = [it.latitude_deg, it.longitude_deg];
      if (it.kind === "loiter") {
        const circle = L.circle(at, {
          radius: it.radius_m,
          className: "loiter-circle ro",
          weight: 1.5,
          dashArray: "5 5",
          fillOpacity: 0.04,
          interactive: false,
        }).addTo(this.group);
        bounds.extend(circle.getBounds());
      } else bounds.extend(at);
      L.marker(at, {
        interactive: false,
        keyboard: false,
        icon: L.divIcon({ className: `gcs-icon ro ${it.kind === "loiter" ? "loiter" : "wp"}`, html: `<span>${i}</span>`, iconSize: [22, 22], iconAnchor: [11, 11] }),
      }).addTo(this.group);
    });
    L.marker([mission.home.latitude_deg, mission.home.longitude_deg], {
      interactive: false,
      keyboard: false,
      icon: L.divIcon({ className: "gcs-icon ro home", html: "<span>H</span>", iconSize: [20, 20], iconAnchor: [10, 10] }),
    }).addTo(this.group);
    this.missionBounds = bounds;
    this.setSceneCamera(mission);
    if (this.fitPending) {
      this.fitPending = false;
      this.map.invalidateSize({ pan: false }); // the fly view's map is narrower than the plan view's
      this.map.fitBounds(bounds, { padding: [40, 40], maxZoom: 18 });
    }
    try {
      const result = await api.post("/api/missions/preview?dt_s=0.25", mission);
      if (this.drawnKey !== key) return;
      const pathGroup = L.layerGroup().addTo(this.group);
      drawPath(pathGroup, result, mission.settings, { faded: true });
    } catch {
      // an unflyable draft shows in the plan view; here the items are enough
    }
  }

  /**
   * Point the 3D view's camera at the mission (viser reads its initial camera from the
   * page's address): from the south-west, above, at the middle of the items.
   */
  setSceneCamera(mission) {
    const frame = $("#scene-frame");
    if (!this.serverInfo.scene_url || !mission.items.length) return;
    const key = `${mission.home.latitude_deg},${mission.home.longitude_deg}`;
    if (frame.getAttribute("src") && this.cameraKey === key) return;
    const plane = tangentPlane(mission.home);
    const enu = mission.items.map((it) => [...plane.toEnu(it.latitude_deg, it.longitude_deg), it.altitude_m]);
    const lo = [0, 1, 2].map((k) => Math.min(...enu.map((p) => p[k])));
    const hi = [0, 1, 2].map((k) => Math.max(...enu.map((p) => p[k])));
    const mid = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
    const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], 100);
    // The look-at point sits east of the middle so that the mission stays clear of
    // viser's control panel on the right.
    mid[0] += 0.18 * size;
    const eye = [mid[0] - 0.35 * size, mid[1] - 0.95 * size, mid[2] + 0.6 * size];
    const vec = (v) => v.map((x) => x.toFixed(1)).join(",");
    const params = new URLSearchParams({
      initialCameraPosition: vec(eye),
      initialCameraLookAt: vec([mid[0], mid[1], mid[2] * 0.5]),
      initialCameraUp: "0,0,1",
      hideViserLogo: "",
    });
    this.cameraKey = key;
    frame.src = `${this.serverInfo.scene_url}?${params}`;
  }

  async showMissionIn3d() {
    if (!this.serverInfo.scene_url || this.draft.id === null) return;
    if (this.flight && ACTIVE.has(this.flight.state)) return;
    try {
      await api.post("/api/scene/show", { mission_id: this.draft.id });
    } catch {
      // 409 while a flight flies: the 3D view follows the flight
    }
  }

  async start() {
    const d = this.draft;
    this.hideError("#flight-error");
    if (d.id === null) {
      this.showError("#flight-error", "Save the mission first: a flight flies a saved revision.");
      return;
    }
    if (d.dirty) {
      const choice = await dialog({
        title: "Unsaved changes",
        body: `Fly revision ${d.revision} as saved, or save your changes and fly those?`,
        buttons: [
          { label: "Cancel", value: null },
          { label: `Fly r${d.revision}`, value: "saved" },
          { label: "Save and fly", value: "save", kind: "primary" },
        ],
      });
      if (!choice) return;
      if (choice === "save" && !(await this.library.save())) return;
    }
    const v = this.vehicle;
    if (!v || !v.connected) {
      this.showError("#flight-error", "No vehicle: choose one above and connect.");
      return;
    }
    const real = v.simulated === false;
    const speedValue = $("#speed-select").value;
    const windSpeed = Number($("#wind-speed").value) || 0;
    const body = {
      mission_id: d.id,
      revision: d.revision,
      speed: real ? 1.0 : speedValue === "max" ? null : Number(speedValue),
      laps: Math.max(1, Math.round(Number($("#laps-input").value) || 1)),
      wind: !real && windSpeed > 0 ? { speed_m_s: windSpeed, from_deg: Number($("#wind-from").value) || 0 } : null,
      confirm: false,
    };
    if (real) {
      const ok = await dialog({
        title: "Fly the real aircraft?",
        body: h("div", {},
          h("p", {}, h("strong", {}, `${d.mission.name} r${d.revision}`), ` on ${v.spec}.`),
          h("p", {}, "The ground station takes control (OFFBOARD) and the aircraft leaves what it is doing to join the mission. Abort puts it in a loiter where it is.")),
        check: "The aircraft is in sight and a safety pilot can take over.",
        buttons: [
          { label: "Cancel", value: false },
          { label: "Fly", value: true, kind: "danger", needsCheck: true },
        ],
      });
      if (ok !== true) return;
      body.confirm = true;
    }
    try {
      const flight = await api.post("/api/flights", body);
      this.setFlight(flight);
      toast(`Flight ${flight.id} starting`, "ok");
    } catch (err) {
      this.showError("#flight-error", err.message);
    }
  }

  async resume() {
    const real = this.flight && this.flight.simulated === false;
    let body;
    if (real) {
      const ok = await dialog({
        title: "Resume on the real aircraft?",
        body: "The aircraft leaves its loiter and rejoins the mission.",
        buttons: [{ label: "Cancel", value: false }, { label: "Resume", value: true, kind: "danger" }],
      });
      if (ok !== true) return;
      body = { confirm: true };
    }
    this.command("resume", body);
  }

  async command(what, body) {
    if (!this.flight) return;
    this.hideError("#flight-error");
    try {
      this.setFlight(await api.post(`/api/flights/${this.flight.id}/${what}`, body));
    } catch (err) {
      this.showError("#flight-error", err.message);
    }
  }

  // --------------------------------------------------------------- telemetry
  onStatus(msg) {
    if (msg.flight) {
      if (!this.flight || this.flight.id !== msg.flight.id) {
        this.setFlight({ id: msg.flight.id, state: msg.flight.state, live: msg.flight });
        api.get(`/api/flights/${msg.flight.id}`).then((f) => this.setFlight(f), () => {});
      } else {
        this.flight.state = msg.flight.state;
        this.flight.live = msg.flight;
      }
    } else if (this.flight && ACTIVE.has(this.flight.state)) {
      this.refreshFlight(); // it ended: fetch how
    }
    this.renderControls();
  }

  onFlightEvent(msg) {
    if (!this.flight || msg.flight_id === this.flight.id || msg.event === "started") {
      api.get(`/api/flights/${msg.flight_id}`).then((f) => {
        this.setFlight(f);
        if (msg.event === "done") {
          this.renderMission();
          this.showMissionIn3d();
        }
      }, () => {});
    }
  }

  onReplan(msg) {
    this.replans.count += 1;
    this.replans.last = msg;
  }

  onState(msg) {
    if (this.flight && msg.flight_id !== this.flight.id) return;
    this.lastState = msg;
    if (!this.flightHome) return;
    const plane = tangentPlane(this.flightHome);
    const ll = plane.toLatLng(msg.p_enu_m[0], msg.p_enu_m[1], msg.p_enu_m[2]);
    this.aircraftLatLng = ll;
    if (this.visible) {
      if (!this.map.hasLayer(this.aircraft)) this.aircraft.addTo(this.map);
      if (!this.map.hasLayer(this.refMarker)) this.refMarker.addTo(this.map);
    }
    this.aircraft.setLatLng(ll);
    const el = this.aircraft.getElement();
    if (el) {
      const yawDeg = (msg.yaw_rad * 180) / Math.PI;
      el.querySelector(".plane").style.transform = `rotate(${yawDeg}deg)`;
      el.querySelector(".plane-tag").textContent = `${fmt(msg.p_enu_m[2], 0)} m · ${fmt(msg.airspeed_m_s, 1)} m/s`;
    }
    if (msg.reference) this.refMarker.setLatLng(plane.toLatLng(...msg.reference.p_enu_m));
    this.trail.push(ll);
    if (this.trail.length > TRAIL_POINTS) this.trail.splice(0, this.trail.length - TRAIL_POINTS);
    this.trailDirty = true;
    if (this.visible && $("#follow-check").checked && !this.map.getBounds().pad(-0.2).contains(ll)) this.map.panTo(ll);
  }

  /** Four times a second: trail, ages, stale/lost states. */
  tick() {
    if (this.trailDirty && this.visible) {
      this.trailLayer.setLatLngs(this.trail);
      this.trailDirty = false;
    }
    if (!this.visible) return;
    this.renderLive();
  }

  /** "live", "stale" or "lost" for the vehicle's telemetry, and its age (s). */
  freshness() {
    const t = this.telemetry;
    if (!t.open || t.serverAge() > 3) return { state: "lost", age: t.stateAge(), why: "no link to the server" };
    const flying = this.flight && ACTIVE.has(this.flight.state);
    if (flying) {
      const age = t.stateAge();
      if (age > LOST_S) return { state: "lost", age, why: "no vehicle state" };
      if (age > STALE_S) return { state: "stale", age };
      return { state: "live", age };
    }
    const link = this.vehicle && this.vehicle.link;
    if (link) {
      const hb = link.last_heartbeat_age_s;
      if (!link.connected || (hb !== null && hb > LOST_S)) return { state: "lost", age: hb, why: "no heartbeat" };
      if (hb !== null && hb > 2) return { state: "stale", age: hb };
      return { state: "live", age: hb };
    }
    return { state: "idle", age: null };
  }

  // ------------------------------------------------------------------ render
  renderVehicle() {
    const v = this.vehicle;
    $("#vehicle-spec").textContent = v ? (v.connected ? `connected: ${v.spec}` : "not connected") : "";
    const problems = [this.connectError, v && v.error].filter(Boolean);
    if (problems.length) this.showError("#vehicle-error", problems.join(" · "));
    else this.hideError("#vehicle-error");
    this.renderLive();
    this.renderControls();
  }

  renderLive() {
    const fresh = this.freshness();
    const v = this.vehicle;
    const msg = this.lastState;
    const flying = this.flight && ACTIVE.has(this.flight.state);
    const state = flying && msg ? msg : v && v.state ? v.state : null;
    const pill = $("#link-pill");
    const label = {
      live: "link OK",
      stale: `stale ${fmt(fresh.age, 1)} s`,
      lost: `LOST${fresh.why ? `: ${fresh.why}` : ""}`,
      idle: v && v.connected ? "ready" : "no vehicle",
    }[fresh.state];
    pill.textContent = label;
    pill.className = `pill pill-${fresh.state}`;
    pill.dataset.state = fresh.state;
    const el = this.aircraft.getElement();
    if (el) {
      el.classList.toggle("stale", fresh.state === "stale");
      el.classList.toggle("lost", fresh.state === "lost");
    }
    const banner = $("#telemetry-banner");
    if (flying && fresh.state !== "live") {
      banner.hidden = false;
      banner.className = `telemetry-banner ${fresh.state}`;
      banner.textContent =
        fresh.state === "stale"
          ? `Telemetry stale: last state ${fmt(fresh.age, 1)} s ago`
          : `Telemetry LOST${fresh.why ? ` (${fresh.why})` : ""}: last state ${Number.isFinite(fresh.age) ? `${fmt(fresh.age, 0)} s` : "never"} ago`;
    } else banner.hidden = true;

    const dim = fresh.state === "stale" || fresh.state === "lost" ? "dim" : "";
    // The server turns the wind vector into speed and "from" direction (one convention).
    const windSpeed = state ? state.wind_speed_m_s : null;
    const windFrom = state ? state.wind_from_deg : null;
    const home = flying ? this.flightHome : this.draft.mission.home;
    const alt = state && state.p_enu_m ? state.p_enu_m[2] : null;
    const link = v && v.link;
    const battery = v && v.state ? v.state.battery_fraction : null;
    const linkText =
      v && v.simulated
        ? "simulated (no radio link)"
        : link
          ? `${link.connected ? "up" : "DOWN"} · ${fmt(link.messages_per_s, 0)} msg/s · ` +
            `${fmt((link.loss_fraction ?? NaN) * 100, 0)} % loss`
          : "—";
    const rows = [
      ["Link", linkText, "link"],
      ["Mode", state ? state.mode : "—", "mode"],
      ["Armed", state ? (state.armed ? "ARMED" : "disarmed") : "—", "armed"],
      ["Airspeed", state ? fmt(state.airspeed_m_s, 1, "m/s") : "—", "airspeed"],
      ["Altitude", alt !== null ? `${fmt(alt, 1)} m above home${home ? ` · ${fmt(alt + home.altitude_amsl_m, 0)} m AMSL` : ""}` : "—", "altitude"],
      ["Wind", windSpeed !== null ? `${fmt(windSpeed, 1)} m/s${windFrom !== null ? ` from ${fmt(windFrom, 0)}°` : ""}` : "—", "wind"],
      ["Battery", battery !== null && battery !== undefined ? fmt(battery * 100, 0, "%") : "—", "battery"],
    ];
    fill($("#status-grid"), ...rows.flatMap(([k, val, key]) => [h("dt", {}, k), h("dd", { class: dim, dataset: { field: key } }, val)]));

    const live = this.flight && this.flight.live;
    const last = this.replans.last;
    const liveRows = this.flight
      ? [
          ["Flight", `${this.flight.id} · ${this.flight.state}`, "flight"],
          ["Time", live ? fmt(live.t_s, 1, "s") : msg ? fmt(msg.t_s, 1, "s") : "—", "time"],
          ["Lap / leg", live ? `${live.lap} / ${live.leg} (${live.kind})` : "—", "leg"],
          ["Tracking error", msg ? fmt(msg.tracking_error_m, 2, "m") : "—", "tracking"],
          ["Replans", `${live ? live.replan_count : this.replans.count}${last ? ` · last ${fmt(last.solve_ms, 1)} ms ${last.status}` : ""}`, "replans"],
          ["Late ticks", live ? `${live.late_ticks} of ${live.ticks}` : "—", "late"],
        ]
      : [];
    fill($("#live-grid"), ...liveRows.flatMap(([k, val, key]) => [h("dt", {}, k), h("dd", { class: flying ? dim : "", dataset: { field: key } }, val)]));
  }

  renderControls() {
    const f = this.flight;
    const state = f ? f.state : null;
    const active = f && ACTIVE.has(state);
    const v = this.vehicle;
    const real = v && v.simulated === false;
    $("#btn-start").disabled = Boolean(active) || !v || !v.connected;
    $("#btn-pause").disabled = state !== "flying";
    $("#btn-resume").disabled = state !== "paused";
    $("#btn-abort").disabled = !active;
    $("#btn-connect").disabled = Boolean(active);
    $("#backend-select").disabled = Boolean(active);
    $("#speed-select").disabled = Boolean(real) || Boolean(active);
    if (real) $("#speed-select").value = "1";
    $("#btn-start").textContent = real ? "▶ Start (real aircraft)" : "▶ Start";
    const pill = $("#flight-pill");
    pill.textContent = state ? `${f.id ? `#${f.id} ` : ""}${state}` : "idle";
    pill.className = `pill pill-flight-${state || "idle"}`;
    pill.dataset.state = state || "idle";
    if (f && f.state === "failed" && f.error) this.showError("#flight-error", `Flight ${f.id} failed: ${f.error}`);
  }

  showError(selector, text) {
    const el = $(selector);
    el.textContent = text;
    el.hidden = false;
  }

  hideError(selector) {
    const el = $(selector);
    el.hidden = true;
    el.textContent = "";
  }
}
