// Mission items on the map and the mouse/keyboard editing of them.
//
// Click the map: a waypoint at the end. Drag a point to move it, the "+" between two
// to insert one there; drag a loiter's radius handle to size its circle, click its
// arrows to turn the other way. The item inspector (right panel) edits the rest.
// In the fly view the same layers are drawn read-only.

import { distanceM, roundDeg, tangentPlane } from "./geo.js";
import { add, fill, h, numberOf } from "./ui.js";

const L = window.L;
const HANDLE_BEARING_DEG = 90; // radius handle on the east side of the circle
const ARROW_BEARINGS_DEG = [0, 180, 270];
const ARROW_SVG = '<svg viewBox="0 0 16 16" width="14" height="14"><path d="M3 2.5 L14 8 L3 13.5 L6 8 Z"/></svg>';

function icon(className, html, size) {
  return L.divIcon({ className: `gcs-icon ${className}`, html, iconSize: [size, size], iconAnchor: [size / 2, size / 2] });
}

function pointOnCircle(item, bearingDeg, radius = item.radius_m) {
  const plane = tangentPlane(item);
  const b = (bearingDeg * Math.PI) / 180;
  return plane.toLatLng(radius * Math.sin(b), radius * Math.cos(b));
}

export class Editor {
  constructor(mapView, draft) {
    this.mapView = mapView;
    this.map = mapView.map;
    this.draft = draft;
    this.editable = true;
    this.problems = new Set();
    this.dragging = null; // what is being dragged: {type, index}
    this.layer = L.layerGroup().addTo(this.map);
    this.routeLayer = L.layerGroup().addTo(this.map);
    // The .plan's geofence and rally points, kept from the file and drawn read-only:
    // this planner does not fly them, the autopilot does (after an upload from QGC).
    this.keptLayer = L.layerGroup().addTo(this.map);
    this.keptKey = "";
    this.views = []; // per item: {kind, marker, circle?, handle?, arrows?}
    this.mids = [];
    this.homeMarker = null;
    this.key = "";

    this.map.on("click", (e) => {
      if (!this.editable) return;
      this.draft.addWaypoint(e.latlng.lat, e.latlng.lng);
    });
    this.map.on("zoomend", () => this.drawRoute());
    mapView.obstacles = () => [
      ...this.draft.items.map((it) => [it.latitude_deg, it.longitude_deg]),
      [this.draft.mission.home.latitude_deg, this.draft.mission.home.longitude_deg],
    ];
    draft.addEventListener("change", (e) => this.sync(e.detail));
    draft.addEventListener("select", () => this.sync({}));
  }

  setVisible(visible) {
    for (const layer of [this.layer, this.routeLayer]) {
      if (visible) layer.addTo(this.map);
      else layer.remove();
    }
  }

  setEditable(editable) {
    this.editable = editable;
    this.mapView.element.classList.toggle("editing", editable);
    this.key = ""; // rebuild: draggability changes
    this.sync({});
  }

  setProblems(indices) {
    const next = new Set(indices);
    if (next.size === this.problems.size && [...next].every((i) => this.problems.has(i))) return;
    this.problems = next;
    this.sync({});
  }

  // ------------------------------------------------------------------- drawing
  sync() {
    const m = this.draft.mission;
    this.mapView.setHome(m.home);
    const key = `${this.editable}|${m.items.map((it) => it.kind).join(",")}`;
    if (key !== this.key) this.rebuild(key);
    else this.update();
    this.syncKept();
    this.mapView.drawAxes();
  }

  syncKept() {
    const kept = this.draft.mission.kept || {};
    const key = JSON.stringify([kept.geofence || null, kept.rally_points || null]);
    if (key === this.keptKey) return;
    this.keptKey = key;
    this.keptLayer.clearLayers();
    const fence = kept.geofence || {};
    const style = (inclusion) => ({
      className: `fence ${inclusion === false ? "exclusion" : "inclusion"}`,
      color: inclusion === false ? "#c0392b" : "#d4a017",
      weight: 2,
      dashArray: "6 4",
      fill: inclusion === false,
      fillOpacity: 0.08,
      interactive: false,
    });
    for (const p of fence.polygons || []) {
      if (Array.isArray(p.polygon) && p.polygon.length >= 3) L.polygon(p.polygon, style(p.inclusion)).addTo(this.keptLayer);
    }
    for (const c of fence.circles || []) {
      const circle = c.circle || {};
      if (Array.isArray(circle.center)) L.circle(circle.center, { radius: circle.radius, ...style(c.inclusion) }).addTo(this.keptLayer);
    }
    ((kept.rally_points || {}).points || []).forEach((pt, i) => {
      L.marker([pt[0], pt[1]], { icon: icon("rally", "<span>R</span>", 20), interactive: false, keyboard: false, title: `rally point ${i}` }).addTo(this.keptLayer);
    });
  }

  rebuild(key) {
    this.key = key;
    this.layer.clearLayers();
    this.views = [];
    const m = this.draft.mission;
    m.items.forEach((item, i) => this.views.push(this.buildItem(item, i)));
    this.buildHome();
    this.update();
  }

  itemIcon(item, i) {
    const classes = [item.kind === "loiter" ? "loiter" : "wp"];
    if (i === this.draft.selected) classes.push("selected");
    if (this.problems.has(i)) classes.push("bad");
    const stateKey = classes.join(" ");
    return { stateKey, icon: icon(stateKey, `<span>${i}</span>`, item.kind === "loiter" ? 30 : 26) };
  }

  buildItem(item, i) {
    const view = { kind: item.kind };
    const { stateKey, icon: ic } = this.itemIcon(item, i);
    view.iconKey = stateKey;
    const marker = L.marker([item.latitude_deg, item.longitude_deg], {
      icon: ic,
      draggable: this.editable,
      keyboard: false,
      zIndexOffset: 1000,
      autoPan: true,
    });
    marker.on("click", () => this.draft.select(i));
    marker.on("dragstart", () => {
      this.dragging = { type: "item", index: i };
      this.draft.select(i);
      this.draft.begin();
    });
    marker.on("drag", (e) => {
      const ll = e.target.getLatLng();
      this.draft.live((m) => {
        m.items[i].latitude_deg = roundDeg(ll.lat);
        m.items[i].longitude_deg = roundDeg(ll.lng);
      }, { item: i });
    });
    marker.on("dragend", () => {
      this.dragging = null;
      this.draft.end();
    });
    view.marker = marker.addTo(this.layer);
    if (item.kind === "loiter") {
      view.circle = L.circle([item.latitude_deg, item.longitude_deg], {
        radius: item.radius_m,
        className: "loiter-circle",
        weight: 2,
        dashArray: "6 5",
        fillOpacity: 0.06,
        bubblingMouseEvents: false,
      }).addTo(this.layer);
      view.circle.on("click", () => this.draft.select(i));
      view.arrows = ARROW_BEARINGS_DEG.map((bearing) => {
        const arrow = L.marker(pointOnCircle(item, bearing), {
          icon: icon("loiter-arrow", `<span>${ARROW_SVG}</span>`, 22),
          keyboard: false,
          zIndexOffset: 500,
          title: "Direction of the loiter (click to reverse)",
        }).addTo(this.layer);
        arrow.on("click", () => {
          if (!this.editable) return;
          this.draft.select(i);
          this.draft.toggleDirection(i);
        });
        return { arrow, bearing };
      });
      if (this.editable) {
        const handle = L.marker(pointOnCircle(item, HANDLE_BEARING_DEG), {
          icon: icon("radius-handle", "", 14),
          draggable: true,
          keyboard: false,
          zIndexOffset: 1500,
          title: "Drag to change the radius",
        }).addTo(this.layer);
        handle.bindTooltip("", { permanent: false, direction: "right", offset: [10, 0], className: "radius-tip" });
        handle.on("dragstart", () => {
          this.dragging = { type: "radius", index: i };
          this.draft.select(i);
          this.draft.begin();
          handle.openTooltip();
        });
        handle.on("drag", (e) => {
          const ll = e.target.getLatLng();
          const it = this.draft.items[i];
          const r = Math.max(1, Math.round(distanceM([it.latitude_deg, it.longitude_deg], [ll.lat, ll.lng])));
          handle.setTooltipContent(`r ${r} m`);
          this.draft.live((m) => {
            m.items[i].radius_m = r;
          });
        });
        handle.on("dragend", () => {
          this.dragging = null;
          const it = this.draft.items[i];
          this.draft.lastLoiter = { radius_m: it.radius_m, clockwise: it.clockwise, exit: it.exit, turns: it.turns, time_s: it.time_s };
          this.draft.end();
          handle.closeTooltip();
          this.update();
        });
        view.handle = handle;
      }
    }
    return view;
  }

  buildHome() {
    const home = this.draft.mission.home;
    this.homeMarker = L.marker([home.latitude_deg, home.longitude_deg], {
      icon: icon("home", "<span>H</span>", 24),
      draggable: this.editable,
      keyboard: false,
      zIndexOffset: 800,
      title: "Home: origin of the local frame and datum of relative altitudes",
    }).addTo(this.layer);
    this.homeMarker.on("dragstart", () => {
      this.dragging = { type: "home" };
      this.draft.begin();
    });
    this.homeMarker.on("drag", (e) => {
      const ll = e.target.getLatLng();
      this.draft.live((m) => {
        m.home.latitude_deg = roundDeg(ll.lat);
        m.home.longitude_deg = roundDeg(ll.lng);
      });
    });
    this.homeMarker.on("dragend", () => {
      this.dragging = null;
      this.draft.end();
    });
  }

  update() {
    const m = this.draft.mission;
    const drag = this.dragging;
    m.items.forEach((item, i) => {
      const view = this.views[i];
      if (!view) return;
      const at = [item.latitude_deg, item.longitude_deg];
      const moving = drag && drag.type === "item" && drag.index === i;
      if (!moving) {
        view.marker.setLatLng(at);
        const { stateKey, icon: ic } = this.itemIcon(item, i);
        if (stateKey !== view.iconKey) {
          view.marker.setIcon(ic);
          view.iconKey = stateKey;
        }
      }
      if (item.kind === "loiter") {
        view.circle.setLatLng(at);
        view.circle.setRadius(item.radius_m);
        const el = view.circle.getElement();
        if (el) {
          el.classList.toggle("selected", i === this.draft.selected);
          el.classList.toggle("bad", this.problems.has(i));
        }
        for (const { arrow, bearing } of view.arrows) {
          arrow.setLatLng(pointOnCircle(item, bearing));
          const heading = bearing + (item.clockwise ? 90 : -90);
          const span = arrow.getElement()?.firstElementChild;
          if (span) span.style.transform = `rotate(${heading - 90}deg)`;
        }
        if (view.handle && !(drag && drag.type === "radius" && drag.index === i)) {
          view.handle.setLatLng(pointOnCircle(item, HANDLE_BEARING_DEG));
        }
      }
    });
    if (this.homeMarker && !(drag && drag.type === "home")) {
      this.homeMarker.setLatLng([m.home.latitude_deg, m.home.longitude_deg]);
    }
    this.drawRoute();
  }

  /** The items joined in order (thin, dashed): the order to fly, not the path. */
  drawRoute() {
    this.routeLayer.clearLayers();
    const items = this.draft.items;
    if (items.length < 2) return;
    const pts = items.map((it) => [it.latitude_deg, it.longitude_deg]);
    L.polyline(pts, { className: "route-line", weight: 1.5, dashArray: "3 6", interactive: false }).addTo(this.routeLayer);
    const loop = this.draft.mission.settings.loop_to;
    if (loop !== null && loop !== undefined && items[loop]) {
      L.polyline([pts[pts.length - 1], pts[loop]], {
        className: "route-line loop-line",
        weight: 1.5,
        dashArray: "2 8",
        interactive: false,
      }).addTo(this.routeLayer);
    }
    if (!this.editable) return;
    for (let i = 0; i + 1 < items.length; i += 1) {
      const a = pts[i];
      const b = pts[i + 1];
      const pa = this.map.latLngToLayerPoint(a);
      const pb = this.map.latLngToLayerPoint(b);
      if (pa.distanceTo(pb) < 44) continue; // too close to tell the "+" from the points
      const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
      const plus = L.marker(mid, {
        icon: icon("insert", "<span>+</span>", 18),
        keyboard: false,
        zIndexOffset: 600,
        title: `Insert a waypoint between ${i} and ${i + 1}`,
      }).addTo(this.routeLayer);
      plus.on("click", () => this.draft.insertWaypoint(i + 1, mid[0], mid[1]));
    }
  }

  /** Fit the map to the mission (items with their circles, and home). */
  fit(padding = 60) {
    const m = this.draft.mission;
    const bounds = L.latLngBounds([[m.home.latitude_deg, m.home.longitude_deg]]);
    for (const it of m.items) {
      if (it.kind === "loiter") {
        for (const b of [0, 90, 180, 270]) bounds.extend(pointOnCircle(it, b));
      } else bounds.extend([it.latitude_deg, it.longitude_deg]);
    }
    if (m.items.length === 0) this.map.setView([m.home.latitude_deg, m.home.longitude_deg], 17);
    else this.map.fitBounds(bounds, { padding: [padding, padding], maxZoom: 18 });
  }

  /** Keyboard shortcuts of the editor; true when the key was used. */
  onKey(e) {
    const d = this.draft;
    const mod = e.ctrlKey || e.metaKey;
    if (mod && !e.shiftKey && e.key.toLowerCase() === "z") {
      d.undo();
      return true;
    }
    if (mod && ((e.shiftKey && e.key.toLowerCase() === "z") || e.key.toLowerCase() === "y")) {
      d.redo();
      return true;
    }
    if (mod || e.altKey) return false;
    const sel = d.selected;
    switch (e.key) {
      case "Delete":
      case "Backspace":
        if (sel === null) return false;
        d.remove(sel);
        return true;
      case "l":
      case "L":
        if (sel === null) return false;
        d.toggleLoiter(sel);
        return true;
      case "r":
      case "R":
        if (sel === null) return false;
        d.toggleDirection(sel);
        return true;
      case "Escape":
        d.select(null);
        return true;
      case "[":
        d.select(sel === null ? d.items.length - 1 : Math.max(0, sel - 1));
        return true;
      case "]":
        d.select(sel === null ? 0 : Math.min(d.items.length - 1, sel + 1));
        return true;
      case "f":
      case "F":
        this.fit();
        return true;
      default:
        return false;
    }
  }
}

/** The item inspector: kind, position, altitude, loiter shape; for the selected item. */
export function renderInspector(root, draft) {
  const i = draft.selected;
  const item = i === null ? null : draft.items[i];
  fill(root);
  if (!item) {
    add(root,
      h("div", { class: "empty-note" },
        draft.items.length
          ? "Select a point on the map or in the list to edit it."
          : "Click on the map to add the first waypoint."),
    );
    return;
  }
  const field = (labelText, input, unit) =>
    h("label", { class: "field" }, h("span", { class: "field-label" }, labelText), input, unit ? h("span", { class: "unit" }, unit) : null);
  const num = (name, value, step, onSet, attrs = {}) => {
    // Text, not type=number: Chromium's number input drops a comma as it is typed, and
    // "12,5" became 125; read here, a comma is the decimal point (numberOf).
    const input = h("input", { type: "text", inputmode: "decimal", step, value: String(value), name, class: "num", ...attrs });
    input.addEventListener("change", () => {
      const x = numberOf(input);
      if (x === null) {
        input.value = String(value);
        return;
      }
      onSet(x);
    });
    return input;
  };
  const segmented = (name, options, current, onSet) =>
    h(
      "div",
      { class: "segmented", role: "group", "aria-label": name },
      options.map(([value, text]) =>
        h("button", {
          type: "button",
          class: value === current ? "active" : "",
          "aria-pressed": String(value === current),
          dataset: { value: String(value) },
          onclick: () => value !== current && onSet(value),
        }, text),
      ),
    );
  const plane = tangentPlane(draft.mission.home);
  const [e, n] = plane.toEnu(item.latitude_deg, item.longitude_deg);
  add(root,
    h("div", { class: "inspector-head" },
      h("span", { class: `badge badge-${item.kind}` }, item.kind === "loiter" ? "Loiter" : "Waypoint"),
      h("strong", {}, ` item ${i}`),
      h("span", { class: "muted" }, ` of ${draft.items.length}`)),
    field("Kind", segmented("kind", [["waypoint", "Waypoint"], ["loiter", "Loiter"]], item.kind, () => draft.toggleLoiter(i))),
    field("Altitude", num("altitude_m", item.altitude_m, 1, (x) => draft.setItem(i, { altitude_m: x })), item.altitude_frame === "amsl" ? "m AMSL" : "m above home"),
    field("Frame", segmented("altitude_frame", [["relative", "Above home"], ["amsl", "AMSL"]], item.altitude_frame, (v) => draft.setItem(i, { altitude_frame: v }))),
    field("Latitude", num("latitude_deg", item.latitude_deg, 0.000001, (x) => draft.setItem(i, { latitude_deg: roundDeg(x) })), "°"),
    field("Longitude", num("longitude_deg", item.longitude_deg, 0.000001, (x) => draft.setItem(i, { longitude_deg: roundDeg(x) })), "°"),
    h("div", { class: "enu-note muted" }, `${e.toFixed(1)} m east, ${n.toFixed(1)} m north of home`),
  );
  if (item.kind === "loiter") {
    add(root,
      field("Radius", num("radius_m", item.radius_m, 1, (x) => draft.setItem(i, { radius_m: x }), { min: 1 }), "m"),
      field("Direction", segmented("clockwise", [[true, "↻ Clockwise"], [false, "↺ Counter"]], item.clockwise, (v) => draft.setItem(i, { clockwise: v }))),
      field("Leaves", h("select", { name: "exit", onchange: (ev) => draft.setItem(i, { exit: ev.target.value }) },
        [["turns", "after turns"], ["time", "after a time"], ["unlimited", "never (final)"], ["altitude", "at its altitude"]].map(([v, t]) =>
          h("option", { value: v, selected: v === item.exit }, t)))),
    );
    if (item.exit === "turns") add(root, field("Turns", num("turns", item.turns, 0.5, (x) => draft.setItem(i, { turns: x }), { min: 0 })));
    if (item.exit === "time") add(root, field("Time", num("time_s", item.time_s, 5, (x) => draft.setItem(i, { time_s: x }), { min: 0 }), "s"));
  } else {
    add(root, field("Hold", num("hold_s", item.hold_s, 1, (x) => draft.setItem(i, { hold_s: x }), { min: 0 }), "s"));
  }
  add(root,
    h("div", { class: "inspector-actions" },
      h("button", { class: "btn", onclick: () => draft.toggleLoiter(i), title: "L" }, item.kind === "loiter" ? "Make waypoint" : "Make loiter"),
      h("button", { class: "btn btn-danger", onclick: () => draft.remove(i), title: "Delete" }, "Delete")),
  );
}
