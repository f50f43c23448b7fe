// The fly view: vehicle choice and status, flight start/pause/resume/abort, the
// aircraft and its trail on the map, the flown mission's planned path, the 3D view.
//
// Positions arrive in ENU metres around the flown mission's home; geo.js turns them
// into latitude and longitude for the map. Telemetry older than a second is
// drawn as stale (grey, with its age counting up), older than five seconds as lost.

import { api } from "./api.js";
import { distanceM, kappaOfBank, tangentPlane, turnSpeedMS } from "./geo.js";
import { drawPath, legLabel, reportLegOf } from "./preview.js";
import { AltitudeProfile } from "./profile.js";
import { ReplanView } from "./replans.js";
import { $, dialog, fill, fmt, fmtDuration, h, toast } from "./ui.js";

const L = window.L;
const STALE_S = 1.0;
const LOST_S = 5.0;
const TRAIL_POINTS = 6000;
const ACTIVE = new Set(["starting", "flying", "paused", "aborting", "stopping"]);
const DEG = 180 / Math.PI;
// The 3D view is laid out at least this wide (CSS px) and scaled down to fit its box:
// below 576 px viser opens its controls as a bottom sheet over the scene.
const SCENE_MIN_WIDTH_PX = 640;

/** Where the flight is, in words: "leg 3 (bernstein)", "holding", "joining". */
export function whereWords(leg, kind) {
  if (kind === "hold") return "holding";
  if (kind === "join") return "joining";
  if (leg === null || leg === undefined) return "—";
  return `leg ${leg}${kind ? ` (${kind})` : ""}`;
}

/** An attitude indicator (roll and pitch) with heading, as SVG text. */
function adiSvg(rollRad, pitchRad, headingDeg) {
  const roll = Number.isFinite(rollRad) ? rollRad * DEG : 0;
  const pitch = Number.isFinite(pitchRad) ? pitchRad * DEG : 0;
  const shift = Math.max(-40, Math.min(40, pitch * 2)); // 2 px per degree
  const marks = [-20, -10, 10, 20].map((p) => `<line x1="-${p % 20 ? 10 : 18}" x2="${p % 20 ? 10 : 18}" y1="${-p * 2}" y2="${-p * 2}" stroke="#fff" stroke-width="1"/>`).join("");
  return `<svg class="adi" viewBox="-56 -56 112 112" role="img" aria-label="attitude: roll ${roll.toFixed(0)}°, pitch ${pitch.toFixed(0)}°">
    <defs><clipPath id="adi-clip"><circle r="52"/></clipPath></defs>
    <g clip-path="url(#adi-clip)"><g transform="rotate(${-roll}) translate(0 ${shift})">
      <rect x="-120" y="-120" width="240" height="120" fill="#4a90d9"/><rect x="-120" y="0" width="240" height="120" fill="#9a6b3f"/>
      <line x1="-120" x2="120" y1="0" y2="0" stroke="#fff" stroke-width="1.5"/>${marks}</g></g>
    <circle r="52" fill="none" stroke="#1b2533" stroke-width="2"/>
    <path d="M-30 0 H-10 L0 8 L10 0 H30" fill="none" stroke="#fbbf24" stroke-width="3"/>
    <text x="0" y="-40" text-anchor="middle" font-size="11" font-weight="700" fill="#fff">${Number.isFinite(headingDeg) ? String(Math.round(headingDeg) % 360).padStart(3, "0") : "---"}°</text>
  </svg>`;
}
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
    this.replans = { count: 0, last: null, total: null };
    this.errors = { connect: null, vehicle: null }; // {text, at}; the newest one shows
    this.dismissed = new Set();
    this.connecting = null;
    this.replanView = new ReplanView($("#replanning"), this.map);
    this.profile = new AltitudeProfile($("#fly-profile"), { flown: true });
    this.flownProfile = [];
    this.windEl = h("div", { class: "wind-indicator", hidden: true, title: "Wind: the arrow points where the air goes" });
    $(".map-wrap").append(this.windEl);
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
    telemetry.addEventListener("message", (e) => this.onMessage(e.detail));
    setInterval(() => this.tick(), 250);
    setInterval(() => this.visible && this.pollVehicle(), 1000);
    this.loadBackends();
    this.loadAirframes();
    this.pollVehicle();
  }

  /**
   * Lay the 3D view out at least SCENE_MIN_WIDTH_PX wide inside, scaled down to its box.
   *
   * Narrower than 576 px (Mantine's "xs"), viser shows its controls as a bottom sheet
   * that opens expanded over the scene and ignores the server's minimize(); at desktop
   * widths the control panel is a window the server can minimise (gcs/server/scene.py).
   */
  fitSceneFrame() {
    const box = $("#scene-box");
    const frame = $("#scene-frame");
    if (!box || !frame) return;
    const fit = () => {
      const w = box.clientWidth;
      const hgt = box.clientHeight;
      if (!w || !hgt) return;
      const scale = Math.min(1, w / SCENE_MIN_WIDTH_PX);
      frame.style.width = `${w / scale}px`;
      frame.style.height = `${hgt / scale}px`;
      frame.style.transform = scale < 1 ? `scale(${scale})` : "";
    };
    new ResizeObserver(fit).observe(box);
    fit();
  }

  bind() {
    this.fitSceneFrame();
    // The operator's choice stands until connected: the status polls must not undo it.
    $("#backend-select").addEventListener("change", () => {
      this.choosing = true;
      this.showConnectionField();
    });
    $("#connection-input").addEventListener("input", () => (this.choosing = true));
    $("#btn-connect").addEventListener("click", () => this.connect());
    $("#btn-connect-cancel").addEventListener("click", () => this.cancelConnect());
    $("#btn-mission-upload").addEventListener("click", () => this.uploadMission());
    $("#btn-mission-download").addEventListener("click", () => this.downloadMission());
    $("#btn-start").addEventListener("click", () => this.start());
    $("#btn-pause").addEventListener("click", () => this.command("pause"));
    $("#btn-resume").addEventListener("click", () => this.resume());
    $("#btn-abort").addEventListener("click", () => this.command("abort"));
    $("#scene-follow").addEventListener("change", (e) => {
      api.post("/api/scene/follow", { follow: e.target.checked }).catch((err) => toast(`3D view: ${err.message}`, "error"));
    });
    this.draft.addEventListener("change", () => {
      this.syncAirframeSelect();
      if (this.visible) this.renderMission();
    });
    // Hold and Abort by key, from any view, while a flight is in the air: H holds
    // (loiters where the aircraft is), Shift+A aborts. Not while typing or in a dialog.
    document.addEventListener("keydown", (e) => {
      const t = e.target;
      if (t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement) return;
      if (document.querySelector(".overlay") || e.ctrlKey || e.metaKey || e.altKey) return;
      if (!this.flight || !ACTIVE.has(this.flight.state)) return;
      if (e.code === "KeyH" && !e.shiftKey && this.flight.state === "flying") {
        e.preventDefault();
        e.stopImmediatePropagation();
        this.command("pause");
      } else if (e.code === "KeyA" && e.shiftKey) {
        e.preventDefault();
        e.stopImmediatePropagation();
        this.command("abort");
      }
    }, true);
  }

  show(visible) {
    this.visible = visible;
    for (const layer of [this.group, this.trailLayer, this.refMarker, this.aircraft]) {
      if (visible && layer !== this.aircraft && layer !== this.refMarker) layer.addTo(this.map);
      else if (!visible) layer.remove();
    }
    this.replanView.show(visible);
    // Where the aircraft was last seen stays on the map (greyed once the flight ends).
    if (visible && this.aircraftLatLng) {
      this.aircraft.addTo(this.map);
      this.refMarker.addTo(this.map);
    }
    this.windEl.hidden = !visible || !this.windShown;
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
      this.setError("vehicle", `The list of vehicles could not be read: ${err.message}`);
    }
    fill($("#backend-select"),
      ...this.backends.map((b) => h("option", { value: b.id, title: b.description }, b.label || b.id)),
    );
    this.syncBackendSelect();
  }

  // The airframes (GET /api/airframes: built-in and stored) and the limits of the one
  // chosen: the flight names it, and the server refuses a mission it cannot fly.
  // The mission names its airframe (settings.airframe): the list shows the mission's,
  // else the server's default, and choosing one stores it in the mission (an edit).
  async loadAirframes() {
    try {
      this.airframes = await api.get("/api/airframes");
    } catch (err) {
      this.airframes = [];
      this.showError("#flight-error", `The list of airframes could not be read: ${err.message}`);
    }
    const select = $("#aircraft-select");
    select.onchange = () => {
      if (select.value && select.value !== this.draft.mission.settings.airframe) {
        this.draft.setSettings({ airframe: select.value });
      }
      this.showAirframeLimits();
    };
    this.syncAirframeSelect();
  }

  syncAirframeSelect() {
    if (!this.airframes) return;
    const select = $("#aircraft-select");
    const named = this.draft.mission.settings.airframe;
    const options = this.airframes.map((a) => h("option", { value: a.name, title: a.description }, a.name));
    // A mission may name an airframe this server does not have (deleted since, or from
    // another server's file): shown as such, and a flight of it is refused with the reason.
    if (named && !this.airframes.some((a) => a.name === named)) {
      options.push(h("option", { value: named, title: "not on this server" }, `${named} (not on this server)`));
    }
    if (select.options.length !== options.length || [...select.options].some((o, i) => o.value !== options[i].value)) {
      fill(select, ...options);
    }
    const fallback = this.airframes.find((a) => a.default);
    select.value = named || (fallback ? fallback.name : "");
    this.showAirframeLimits();
  }

  showAirframeLimits() {
    const a = (this.airframes || []).find((x) => x.name === $("#aircraft-select").value);
    const l = a ? a.limits : null;
    $("#aircraft-limits").textContent = l
      ? `${fmt(l.mass_kg, 1)} kg, cruise ${fmt(l.cruise_airspeed_m_s, 0)} m/s (${fmt(l.min_airspeed_m_s, 0)}–${fmt(l.max_airspeed_m_s, 0)}), stall ${fmt(l.stall_speed_m_s, 1)} m/s, bank ≤ ${fmt(l.bank_limit_deg, 0)}°, turn radius ≥ ${fmt(l.min_turn_radius_m, 0)} m at cruise`
      : "";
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
    if (needs) this.listSerialPorts();
  }

  // The serial ports a radio may be on, offered beside the usual UDP addresses.
  async listSerialPorts() {
    try {
      const r = await api.get("/api/vehicle/serial-ports");
      const options = ["udpin://0.0.0.0:14540", "udpin://0.0.0.0:14550", ...r.ports.map((p) => p.connection)];
      $("#connection-options").replaceChildren(...options.map((value) => h("option", { value })));
    } catch {
      // the list is a convenience: typing the connection still works
    }
  }

  // Missions to and from a MAVLink vehicle (the mission protocol; the API says why not).
  async uploadMission() {
    if (this.draft.id === null) {
      toast("Save the mission first: the vehicle gets a stored mission.", "error");
      return;
    }
    try {
      const r = await api.post("/api/vehicle/mission/upload", { mission_id: this.draft.id });
      toast(r.detail, "ok");
    } catch (err) {
      toast(`Mission upload: ${err.message}`, "error");
    }
  }

  async downloadMission() {
    try {
      const m = await api.post("/api/vehicle/mission/download", {});
      toast(`The vehicle's mission is saved as mission #${m.id}`, "ok");
      await this.library.refresh();
    } catch (err) {
      toast(`Mission download: ${err.message}`, "error");
    }
  }

  async connect() {
    const backend = $("#backend-select").value;
    const body = { backend };
    const b = this.backendOf(backend);
    if (b && b.needs_connection) body.connection = $("#connection-input").value.trim() || $("#connection-input").placeholder;
    const before = this.vehicle && this.vehicle.connected ? this.vehicle.spec : null;
    const button = $("#btn-connect");
    const cancel = $("#btn-connect-cancel");
    const controller = new AbortController();
    this.connecting = controller;
    button.disabled = true;
    button.textContent = "Connecting…";
    cancel.hidden = false;
    this.errors.connect = null;
    try {
      this.vehicle = await api.post("/api/vehicle/connect", body, { signal: controller.signal });
      this.choosing = false;
      toast(`Vehicle: ${this.vehicle.spec}`, "ok");
    } catch (err) {
      const still = before ? ` Still connected: ${before}.` : "";
      // Kept until the next attempt: the status polls must not wipe it.
      if (err.name === "AbortError" || err.status === 409) {
        this.setError("connect", `Connection cancelled.${still}`);
      } else {
        const reason = err.message.replace(/^cannot connect to [^:]+:[^ ]*: /, "");
        this.setError("connect", `Could not connect to ${body.connection || backend}: ${reason}.${still}`);
      }
      this.choosing = false; // show the vehicle that is connected, not the failed choice
    } finally {
      if (this.connecting === controller) this.connecting = null;
      button.disabled = false;
      button.textContent = "Connect";
      cancel.hidden = true;
      this.pollVehicle();
    }
  }

  /** Give up the connect in progress: the server drops it, the vehicle before stays. */
  async cancelConnect() {
    const controller = this.connecting;
    if (!controller) return;
    try {
      await api.post("/api/vehicle/connect/cancel");
    } catch {
      // the server is away: the banner says so; the abort below still frees the page
    }
    controller.abort();
  }

  /** One current error for the vehicle box: the newest of the connect's and the vehicle's. */
  setError(kind, text) {
    const now = performance.now();
    if (!text) this.errors[kind] = null;
    else if (!this.errors[kind] || this.errors[kind].text !== text) this.errors[kind] = { text, at: now };
    const shown = Object.values(this.errors)
      .filter((e) => e && !this.dismissed.has(e.text))
      .sort((a, b) => b.at - a.at)[0];
    const box = $("#vehicle-error");
    if (!shown) {
      box.hidden = true;
      fill(box);
      return;
    }
    if (box.dataset.text !== shown.text) {
      fill(box, h("button", { class: "error-dismiss", title: "Dismiss", onclick: () => {
        this.dismissed.add(shown.text);
        this.setError(kind, this.errors[kind] && this.errors[kind].text);
      } }, "×"), h("span", {}, shown.text));
      box.dataset.text = shown.text;
    }
    box.hidden = false;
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
      this.replans = { count: 0, last: null, total: null };
      this.flownProfile = [];
      this.profile.setFlown([]);
      this.replanView.reset();
      this.loadFlightMission(flight.id);
    }
    const live = this.flight.live;
    if (live && Number.isFinite(live.replan_count)) this.replans.total = Math.max(this.replans.total ?? 0, live.replan_count);
    this.renderControls();
  }

  async loadFlightMission(id) {
    try {
      const rev = await api.get(`/api/flights/${id}/mission`);
      this.flightHome = rev.mission.home;
      this.flownMission = rev.mission;
      this.replanView.setContext(rev.mission.home, rev.mission.settings.kappa_max);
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
      this.planned = { result, mission };
      this.profile.setPlan(result, mission.settings, mission);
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
      aircraft: $("#aircraft-select").value || null,
      confirm: false,
    };
    if (real) {
      const ok = await dialog({
        title: "Fly the real aircraft?",
        body: h("div", {},
          h("p", {}, h("strong", {}, `${d.mission.name} r${d.revision}`), ` on ${v.spec}.`),
          this.confirmFacts(v, d.mission),
          h("p", {}, "The ground station takes control (OFFBOARD) and the aircraft leaves what it is doing to join the mission. Hold (H) and Abort (Shift+A) loiter where it is.")),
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

  /**
   * What the pilot should know before the ground station takes the aircraft: how far
   * it flies to join, how much it climbs or descends, battery, link, and what PX4 does
   * when the link is lost.
   */
  confirmFacts(v, mission) {
    const st = v.state || {};
    const first = mission.items[0];
    const facts = [];
    const known = (x) => x !== null && x !== undefined && Number.isFinite(x);
    if (first && known(st.latitude_deg) && known(st.longitude_deg)) {
      const dist = distanceM([st.latitude_deg, st.longitude_deg], [first.latitude_deg, first.longitude_deg]);
      facts.push(["Join distance", `${fmt(dist, 0)} m to item 0 (${first.kind})`, dist > 1000 ? "bad" : "", "join"]);
    } else facts.push(["Join distance", "unknown: the vehicle reports no position", "bad", "join"]);
    if (first && known(st.altitude_amsl_m)) {
      const target = first.altitude_frame === "amsl" ? first.altitude_m : first.altitude_m + mission.home.altitude_amsl_m;
      const dz = target - st.altitude_amsl_m;
      facts.push(["Altitude change", `${dz >= 0 ? "climbs" : "descends"} ${fmt(Math.abs(dz), 0)} m (to ${fmt(target, 0)} m AMSL)`, Math.abs(dz) > 100 ? "bad" : "", "altitude"]);
    } else facts.push(["Altitude change", "unknown: the vehicle reports no altitude", "bad", "altitude"]);
    const battery = st.battery_fraction;
    facts.push(["Battery", known(battery) ? fmt(battery * 100, 0, "%") : "not reported", !known(battery) || battery < 0.3 ? "bad" : "", "battery"]);
    const link = v.link;
    facts.push(["Link", link
      ? `${link.connected ? "up" : "DOWN"} · ${fmt(link.messages_per_s, 0)} msg/s · ${fmt((link.loss_fraction ?? NaN) * 100, 0)} % loss · heartbeat ${fmt(link.last_heartbeat_age_s, 1)} s ago`
      : "no link report", !link || !link.connected || (link.loss_fraction ?? 0) > 0.1 ? "bad" : "", "link"]);
    const fs = v.failsafe;
    const warned = fs && fs.warnings && fs.warnings.length;
    facts.push(["If the link is lost", fs
      ? `${fs.link_loss_action}${warned ? ` — ${fs.warnings.join("; ")}` : ""}`
      : "not reported by the vehicle: check COM_OBL_RC_ACT (offboard loss) and NAV_DLL_ACT (data link loss) on it", !fs || warned ? "bad" : "", "failsafe"]);
    return h("dl", { class: "confirm-facts" }, facts.flatMap(([k, val, cls, key]) => [h("dt", {}, k), h("dd", { class: cls, dataset: { fact: key } }, val)]));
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
      const verb = { pause: "Hold", resume: "Resume", abort: "Abort" }[what] || what;
      this.showError("#flight-error", `${verb} refused: ${err.message}`);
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
      // The runner's count, kept when the flight ends and its progress is gone.
      const n = msg.flight.replan_count;
      if (Number.isFinite(n)) this.replans.total = Math.max(this.replans.total ?? 0, n);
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

  // What the vehicle said (PX4's STATUSTEXT, failsafe warnings, link losses): newest
  // first, the last 50; an operator must see "Failsafe: ..." without opening a log.
  onMessage(msg) {
    const list = $("#fly-messages [data-role=list]");
    if (!list) return;
    const severe = /^(EMERGENCY|ALERT|CRITICAL|ERROR)\b/.test(msg.text) || msg.kind === "link_lost" || msg.kind === "offboard_lost";
    const warn = severe ? "" : /^WARNING\b/.test(msg.text) || msg.kind === "warning" || msg.kind === "resume_refused" || msg.kind === "wind_over_plan" ? " warn" : "";
    const when = msg.t_s === null ? new Date(msg.server_time_s * 1000).toLocaleTimeString() : `T+${fmt(msg.t_s, 1)} s`;
    list.prepend(h("li", { class: `vehicle-message${severe ? " bad" : warn}` }, h("span", { class: "muted" }, `${when} ${msg.kind}`), " ", msg.text));
    while (list.children.length > 50) list.lastElementChild.remove();
    $("#fly-messages").hidden = false;
  }

  onReplan(msg) {
    if (this.flight && msg.flight_id !== this.flight.id) return;
    this.replans.count += 1;
    this.replans.last = msg;
    if (this.flownMission && !this.replanView.home) this.replanView.setContext(this.flownMission.home, this.flownMission.settings.kappa_max);
    this.replanView.onReplan(msg);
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
    this.addFlownProfile(msg);
    this.trail.push(ll);
    if (this.trail.length > TRAIL_POINTS) this.trail.splice(0, this.trail.length - TRAIL_POINTS);
    this.trailDirty = true;
    if (this.visible && $("#follow-check").checked && !this.map.getBounds().pad(-0.2).contains(ll)) this.map.panTo(ll);
  }

  /** The flown altitude at the planned distance of the reference point being chased. */
  addFlownProfile(msg) {
    const plan = this.planned && this.planned.result.samples;
    if (!plan || !msg.reference || !this.profile.dist || !this.profile.dist.length) return;
    const n = plan.t.length;
    const dt = plan.dt_s || 0.25;
    let k = Math.round(msg.reference.t_s / dt);
    if (k >= n) k %= n; // later laps fold onto the first (the profile shows one lap)
    const x = this.profile.dist[Math.max(0, k)];
    const pts = this.flownProfile;
    const prev = pts[pts.length - 1];
    if (prev && prev[0] !== null && x < prev[0] - 50) pts.push([null, null]); // a new lap
    if (!prev || prev[0] === null || Math.abs(x - prev[0]) >= 2) {
      pts.push([x, msg.p_enu_m[2]]);
      if (pts.length > 4000) pts.splice(0, pts.length - 4000);
      this.profileDirty = true;
    }
  }

  /** Four times a second: trail, ages, stale/lost states. */
  tick() {
    if (this.trailDirty && this.visible) {
      this.trailLayer.setLatLngs(this.trail);
      this.trailDirty = false;
    }
    if (this.profileDirty && this.visible) {
      this.profile.setFlown(this.flownProfile);
      this.profileDirty = false;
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
    this.setError("vehicle", v && v.error ? `Vehicle: ${v.error}` : null);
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
      el.classList.toggle("stale", flying && fresh.state === "stale");
      el.classList.toggle("lost", flying && fresh.state === "lost");
      // The flight is over: the aircraft on the map is where it was, not where it is.
      el.classList.toggle("ended", !flying);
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
    // One count, the runner's (every replan it ran, kept ones included): it does not
    // fall back to the messages received when the flight ends.
    const metricsReplans = this.flight && this.flight.metrics && this.flight.metrics.replans
      ? Object.values(this.flight.metrics.replans).reduce((a, b) => a + b, 0)
      : null;
    const replanCount = live && Number.isFinite(live.replan_count) ? live.replan_count : this.replans.total ?? metricsReplans ?? this.replans.count;
    // Past the bank limit's curvature, not κ max: legs ease into tighter loiters.
    const ms = this.flownMission && this.flownMission.settings;
    const kBank = ms ? kappaOfBank(ms.bank_limit_deg, turnSpeedMS(ms)) : null;
    const overKappa = last && kBank && last.max_abs_kappa > kBank * 1.05;
    const legText = (lap, leg, kind) => {
      if (kind === "hold" || kind === "join") return `lap ${lap} · ${whereWords(leg, kind)}`;
      const rl = this.planned && this.reportLeg(leg);
      return `lap ${lap} · ${rl ? legLabel(rl, this.flownMission) : whereWords(leg, kind)}`;
    };
    const liveRows = this.flight
      ? [
          ["Flight", `${this.flight.id} · ${this.flight.state}`, "flight"],
          ["Time", live && Number.isFinite(live.t_s) ? fmt(live.t_s, 1, "s") : msg ? fmt(msg.t_s, 1, "s") : "—", "time"],
          ["Where", live && live.kind ? legText(live.lap, live.leg, live.kind) : msg ? legText(msg.lap, msg.leg, msg.kind) : "—", "leg"],
          ["Tracking error", msg ? fmt(msg.tracking_error_m, 2, "m") : "—", "tracking"],
          ["Replans", `${replanCount}${last ? ` · last ${fmt(last.solve_ms, 1)} ms ${last.status}${overKappa ? `, κ ${fmt(last.max_abs_kappa, 3)} 1/m: past the bank limit` : ""}` : ""}`, "replans"],
          ["Late ticks", live && Number.isFinite(live.ticks) ? `${live.late_ticks} of ${live.ticks}` : "—", "late"],
        ]
      : [];
    fill($("#live-grid"), ...liveRows.flatMap(([k, val, key]) => [h("dt", {}, k), h("dd", { class: flying ? dim : "", dataset: { field: key } }, val)]));
    this.renderInstruments(state, flying, dim);
    this.renderWind(windSpeed, windFrom, dim);
  }

  /** The report leg (preview of the flown mission) of a planner leg number, or null. */
  reportLeg(legNumber) {
    const r = this.planned && this.planned.result;
    if (!r || !r.samples) return null;
    const idx = reportLegOf(r.samples);
    const at = r.samples.leg.indexOf(legNumber);
    return at >= 0 ? r.report.legs[idx[at]] || null : null;
  }

  /**
   * The next item: on a leg through waypoints, the first of its waypoints still ahead
   * of the aircraft (in front of it along its ground track); in a loiter, the first item
   * of the leg after it. Distance is straight-line, time at the current ground speed.
   */
  nextItem(state) {
    const m = this.flownMission;
    if (!m || !state || !state.p_enu_m || !this.planned) return null;
    const kind = state.kind;
    if (kind === "hold" || kind === "join") return { words: kind === "hold" ? "holding (no next item)" : "joining the mission" };
    const legs = this.planned.result.report.legs;
    const leg = this.reportLeg(state.leg);
    if (!leg) return null;
    const plane = tangentPlane(m.home);
    const at = (i) => plane.toEnu(m.items[i].latitude_deg, m.items[i].longitude_deg);
    const [ve, vn] = state.v_enu_m_s || [0, 0];
    const ahead = (i) => {
      const [e, n] = at(i);
      return (e - state.p_enu_m[0]) * ve + (n - state.p_enu_m[1]) * vn > 0;
    };
    let index = null;
    if (leg.kind === "bernstein") index = leg.items.find((i) => ahead(i)) ?? null;
    if (index === null) {
      const following = legs[(leg.index + 1) % legs.length];
      index = following && following.items.length ? following.items[0] : null;
    }
    if (index === null) return { words: "final loiter: no next item" };
    const [e, n] = at(index);
    const dist = Math.hypot(e - state.p_enu_m[0], n - state.p_enu_m[1]);
    const gs = Math.hypot(ve, vn);
    return { index, kind: m.items[index].kind, dist, time: gs > 1 ? dist / gs : null };
  }

  renderInstruments(state, flying, dim) {
    const root = $("#instruments");
    if (!root) return;
    const heading = state && Number.isFinite(state.yaw_rad) ? ((state.yaw_rad * DEG) % 360 + 360) % 360 : NaN;
    const v = state && state.v_enu_m_s;
    const gs = v ? Math.hypot(v[0], v[1]) : null;
    const throttle = state ? state.throttle : null;
    const next = flying ? this.nextItem(state) : null;
    const nextText = !next ? "—" : next.words ? next.words : `item ${next.index} (${next.kind}): ${fmt(next.dist, 0)} m · ${next.time !== null ? fmtDuration(next.time) : "—"}`;
    root.classList.toggle("ended", !flying);
    root.dataset.state = flying ? "flying" : "ended";
    const rows = [
      ["Roll", state ? fmt(state.roll_rad * DEG, 1, "°") : "—", "roll"],
      ["Pitch", state ? fmt(state.pitch_rad * DEG, 1, "°") : "—", "pitch"],
      ["Heading", Number.isFinite(heading) ? `${String(Math.round(heading) % 360).padStart(3, "0")}°` : "—", "heading"],
      ["Airspeed", state ? fmt(state.airspeed_m_s, 1, "m/s") : "—", "airspeed"],
      ["Ground speed", gs !== null ? fmt(gs, 1, "m/s") : "—", "groundspeed"],
      ["Throttle", throttle !== null && throttle !== undefined && Number.isFinite(throttle)
        ? h("span", {}, h("span", { class: "throttle-bar" }, h("i", { style: `width:${Math.round(Math.max(0, Math.min(1, throttle)) * 100)}%` })), fmt(throttle * 100, 0, "%"))
        : "—", "throttle"],
      ["Next", nextText, "next"],
    ];
    const adi = h("div", { class: "adi-wrap" });
    adi.innerHTML = adiSvg(state ? state.roll_rad : NaN, state ? state.pitch_rad : NaN, heading);
    fill(root,
      adi,
      h("dl", {}, rows.flatMap(([k, val, key]) => [h("dt", {}, k), h("dd", { class: flying ? dim : "dim", dataset: { inst: key } }, val)])),
    );
  }

  /** The wind on the map: an arrow pointing where the air goes, its speed and origin. */
  renderWind(speed, fromDeg, dim) {
    const el = this.windEl;
    this.windShown = speed !== null && speed !== undefined && Number.isFinite(speed);
    el.hidden = !this.visible || !this.windShown;
    if (el.hidden) return;
    const calm = fromDeg === null || fromDeg === undefined || speed < 0.1;
    const towards = calm ? 0 : (fromDeg + 180) % 360;
    fill(el,
      h("span", { class: "wind-arrow", style: `transform: rotate(${towards}deg)`, hidden: calm }, "↑"),
      h("span", { class: `wind-text ${dim}` }, calm ? "wind calm" : `wind ${fmt(speed, 1)} m/s from ${fmt(fromDeg, 0)}°`),
    );
    el.dataset.fromDeg = calm ? "" : String(fromDeg);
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
    $("#vehicle-mission").hidden = !(real && v.connected);
    $("#btn-mission-upload").disabled = Boolean(active);
    $("#btn-mission-download").disabled = Boolean(active);
    $("#backend-select").disabled = Boolean(active);
    $("#speed-select").disabled = Boolean(real) || Boolean(active);
    if (real) $("#speed-select").value = "1";
    $("#btn-start").textContent = real ? "▶ Start (real aircraft)" : "▶ Start";
    document.body.classList.toggle("flight-active", Boolean(active));
    $("#flight-bar-what").textContent = active
      ? `Flight ${f.id}: ${f.mission_name || ""} on ${f.vehicle || (v && v.spec) || "the vehicle"}${f.simulated === false ? " (REAL AIRCRAFT)" : ""}`
      : v && v.connected ? `Vehicle: ${v.spec}${real ? " (real aircraft)" : ""}` : "No vehicle connected";
    const pill = $("#flight-pill");
    pill.textContent = state ? `${f.id ? `#${f.id} ` : ""}${state}` : "idle";
    pill.className = `pill pill-flight-${state || "idle"}`;
    pill.dataset.state = state || "idle";
    const bad = ["failed", "error", "crashed", "lost_control", "diverged", "vehicle_lost"];
    if (f && bad.includes(f.state) && f.error) this.showError("#flight-error", `Flight ${f.id} ${f.state.replace("_", " ")}: ${f.error}`);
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
