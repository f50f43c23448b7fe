// The mission being edited: the document, its selection, undo/redo, dirty tracking.
//
// The document is the API's mission body (docs/server.md) and nothing else, so what the
// editor shows is what gets saved, previewed and exported. Every edit goes through
// `edit()` (one undo step) or a gesture (`begin()`, any number of `live()` updates
// while dragging, `end()`: one undo step). Listeners get a "change" event with
// `detail.live` true during gestures, and "select" when the selection moves.

import { kappaOfBank, roundDeg, turnSpeedMS } from "./geo.js";

const UNDO_LIMIT = 200;

export const DEFAULT_HOME = { latitude_deg: 40.592, longitude_deg: -73.999, altitude_amsl_m: 3.0 };
export const DEFAULT_ALTITUDE_M = 50;

// The settings a new mission starts with are the server's (GET /api/server
// `settings_defaults`, built from gcs.mission.MissionSettings), given once at startup by
// useSettingsDefaults. Until then, or without a server, a mission starts with none and
// the server fills in its own defaults when it is saved.
let settingsDefaults = {};

export function useSettingsDefaults(defaults) {
  settingsDefaults = { ...(defaults || {}) };
}

export function defaultSettings() {
  return { ...settingsDefaults };
}

export function emptyMission(home = DEFAULT_HOME, name = "new mission") {
  return { name, home: { ...home }, settings: defaultSettings(), items: [] };
}

const clone = (x) => JSON.parse(JSON.stringify(x));

/** Smallest loiter radius (m) the bank limit allows at the turn speed (cruise + the wind
 * planned for): (V + w)^2 / (g tan(phi)). */
export function minLoiterRadiusM(settings) {
  return 1 / kappaOfBank(settings.bank_limit_deg, turnSpeedMS(settings));
}

/** A loiter radius comfortably above the bank limit's minimum, in whole 5 m. */
export function defaultRadiusM(settings) {
  const r = minLoiterRadiusM(settings);
  return Number.isFinite(r) && r > 0 ? Math.max(30, Math.ceil((1.5 * r) / 5) * 5) : 45;
}

export function makeWaypoint(lat, lon, altitude_m, frame = "relative") {
  return {
    kind: "waypoint",
    latitude_deg: roundDeg(lat),
    longitude_deg: roundDeg(lon),
    altitude_m,
    altitude_frame: frame,
    hold_s: 0.0,
    acceptance_radius_m: 0.0,
  };
}

export function toLoiter(item, { radius_m, clockwise = true, exit = "turns", turns = 1.0, time_s = 0.0 }) {
  return {
    kind: "loiter",
    latitude_deg: item.latitude_deg,
    longitude_deg: item.longitude_deg,
    altitude_m: item.altitude_m,
    radius_m,
    clockwise,
    exit,
    turns,
    time_s,
    altitude_frame: item.altitude_frame || "relative",
    heading_required: false,
  };
}

export function toWaypoint(item) {
  return makeWaypoint(item.latitude_deg, item.longitude_deg, item.altitude_m, item.altitude_frame);
}

export class Draft extends EventTarget {
  constructor() {
    super();
    this.id = null; // stored mission id, null for a mission never saved
    this.revision = null;
    this.mission = emptyMission();
    this.baseline = JSON.stringify(this.mission);
    this.undoStack = [];
    this.redoStack = [];
    this.selected = null;
    this.gesture = null;
    // What a loiter made from a waypoint starts with: the last loiter's shape.
    this.lastLoiter = null;
  }

  get dirty() {
    return JSON.stringify(this.mission) !== this.baseline;
  }

  get items() {
    return this.mission.items;
  }

  /** Replace everything (a mission opened, imported, created): no undo across it. */
  load({ id = null, revision = null, mission }) {
    this.id = id;
    this.revision = revision;
    this.mission = clone(mission);
    this.mission.settings = { ...defaultSettings(), ...(this.mission.settings || {}) };
    this.baseline = id === null ? JSON.stringify(emptyMission(this.mission.home)) : JSON.stringify(this.mission);
    this.undoStack = [];
    this.redoStack = [];
    this.selected = null;
    this.gesture = null;
    this.emit("load");
    this.emit("change", { structural: true });
    this.emit("select");
  }

  /** The server accepted this document as `revision` of mission `id`. */
  markSaved(id, revision, mission) {
    this.id = id;
    this.revision = revision;
    this.baseline = JSON.stringify(mission);
    // Keep the editor's document when it is the one saved (the server may add defaults).
    if (JSON.stringify(this.mission) !== this.baseline) {
      const selected = this.selected;
      this.mission = clone(mission);
      this.selected = selected !== null && selected < this.items.length ? selected : null;
    }
    this.emit("saved");
    this.emit("change", { structural: true, saved: true });
  }

  body() {
    return clone(this.mission);
  }

  emit(type, detail = {}) {
    this.dispatchEvent(new CustomEvent(type, { detail }));
  }

  // ------------------------------------------------------------------ editing
  /** One undoable edit: `fn(mission)` changes the document in place. */
  edit(fn, { structural = false } = {}) {
    if (this.gesture) this.end();
    const before = JSON.stringify(this.mission);
    const selectedBefore = this.selected;
    fn(this.mission);
    if (JSON.stringify(this.mission) === before) {
      if (this.selected !== selectedBefore) this.emit("select");
      return false;
    }
    this.push(before, selectedBefore);
    this.emit("change", { structural });
    this.emit("select");
    return true;
  }

  begin() {
    if (this.gesture) this.end();
    this.gesture = { before: JSON.stringify(this.mission), selected: this.selected };
  }

  /** One update of a gesture; `item`: the index of the item being moved, if one is. */
  live(fn, { item = null } = {}) {
    if (!this.gesture) this.begin();
    fn(this.mission);
    this.emit("change", { live: true, item });
  }

  end() {
    const g = this.gesture;
    this.gesture = null;
    if (!g) return;
    if (JSON.stringify(this.mission) !== g.before) {
      this.push(g.before, g.selected);
      this.emit("change", { gestureEnd: true });
    }
  }

  push(before, selected) {
    this.undoStack.push({ doc: before, selected });
    if (this.undoStack.length > UNDO_LIMIT) this.undoStack.shift();
    this.redoStack = [];
  }

  get canUndo() {
    return this.undoStack.length > 0;
  }

  get canRedo() {
    return this.redoStack.length > 0;
  }

  undo() {
    this.travel(this.undoStack, this.redoStack);
  }

  redo() {
    this.travel(this.redoStack, this.undoStack);
  }

  travel(from, to) {
    if (this.gesture) this.end();
    const step = from.pop();
    if (!step) return;
    to.push({ doc: JSON.stringify(this.mission), selected: this.selected });
    this.mission = JSON.parse(step.doc);
    this.selected = step.selected !== null && step.selected < this.items.length ? step.selected : null;
    this.emit("change", { structural: true });
    this.emit("select");
  }

  select(index) {
    const next = index === null || index === undefined || index < 0 || index >= this.items.length ? null : index;
    if (next === this.selected) return;
    this.selected = next;
    this.emit("select");
  }

  // --------------------------------------------------------- item operations
  /** Append a waypoint (altitude of the previous item), select it. */
  addWaypoint(lat, lon) {
    this.edit((m) => {
      const last = m.items[m.items.length - 1];
      const alt = last ? last.altitude_m : DEFAULT_ALTITUDE_M;
      m.items.push(makeWaypoint(lat, lon, alt, last ? last.altitude_frame : "relative"));
      this.selected = m.items.length - 1;
    }, { structural: true });
  }

  /** Insert a waypoint at `index` (before the item now there), select it. */
  insertWaypoint(index, lat, lon) {
    this.edit((m) => {
      const prev = m.items[index - 1];
      const next = m.items[index];
      const near = [prev, next].filter(Boolean);
      const alt = near.length ? near.reduce((s, it) => s + it.altitude_m, 0) / near.length : DEFAULT_ALTITUDE_M;
      const frame = (prev || next || {}).altitude_frame || "relative";
      m.items.splice(index, 0, makeWaypoint(lat, lon, Math.round(alt * 10) / 10, frame));
      const loop = m.settings.loop_to;
      if (loop !== null && loop !== undefined && loop >= index && index > 0) m.settings.loop_to = loop + 1;
      this.selected = index;
    }, { structural: true });
  }

  remove(index) {
    if (index === null || index < 0 || index >= this.items.length) return;
    this.edit((m) => {
      m.items.splice(index, 1);
      const loop = m.settings.loop_to;
      if (loop !== null && loop !== undefined) {
        if (m.items.length === 0) m.settings.loop_to = null;
        else if (loop > index) m.settings.loop_to = loop - 1;
        else if (loop >= m.items.length) m.settings.loop_to = m.items.length - 1;
      }
      this.selected = m.items.length ? Math.min(index, m.items.length - 1) : null;
    }, { structural: true });
  }

  /** Waypoint <-> loiter, keeping position and altitude. */
  toggleLoiter(index) {
    const item = this.items[index];
    if (!item) return;
    this.edit((m) => {
      if (item.kind === "loiter") {
        this.lastLoiter = { radius_m: item.radius_m, clockwise: item.clockwise, exit: item.exit, turns: item.turns, time_s: item.time_s };
        m.items[index] = toWaypoint(item);
      } else {
        const shape = this.lastLoiter || { radius_m: defaultRadiusM(m.settings) };
        m.items[index] = toLoiter(item, shape);
      }
    }, { structural: true });
  }

  toggleDirection(index) {
    const item = this.items[index];
    if (!item || item.kind !== "loiter") return;
    this.edit((m) => {
      m.items[index].clockwise = !m.items[index].clockwise;
    });
  }

  /** Set fields of one item (one undo step). */
  setItem(index, fields) {
    if (!this.items[index]) return;
    this.edit((m) => Object.assign(m.items[index], fields));
  }

  setSettings(fields) {
    this.edit((m) => Object.assign(m.settings, fields));
  }
}
