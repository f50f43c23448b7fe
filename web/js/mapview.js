// The 2D map: Leaflet on a plain metric grid around home, optional XYZ tiles.
//
// The field often has no internet: the grid (ENU metres around the mission's home,
// labelled along the map's edges) is always there, and tiles, when configured, are
// drawn under it. A tile that cannot be fetched is simply left out (a transparent
// image), never an error. Tiles come from the URL template in the map settings
// (stored in this browser), or from the one the server advertises; see docs/browser.md.

import { tangentPlane } from "./geo.js";
import { dialog, fill, h, toast } from "./ui.js";

const L = window.L;
const TILE_KEY = "gcs.tiles";
const BLANK_TILE = "data:image/gif;base64,R0lGODlhAQABAIAAAAAAAP///yH5BAEAAAAALAAAAAABAAEAAAIBRAA7";
const SOURCE_LABELS = { default: "The server's tiles", osm: "OpenStreetMap", satellite: "Satellite" };
const SOURCE_ATTRIBUTION = { osm: "© OpenStreetMap contributors" };
const STEPS_M = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000];

/** Grid spacing (minor, major) in metres for a scale in metres per pixel. */
export function gridSpacing(metresPerPixel, minPixels = 14) {
  const minor = STEPS_M.find((s) => s / metresPerPixel >= minPixels) || STEPS_M[STEPS_M.length - 1];
  const lead = minor / 10 ** Math.floor(Math.log10(minor));
  return { minor, major: minor * (lead === 5 ? 2 : 5) };
}

/**
 * The multiples of `step` from `lo` to `hi`: none when there would be more than `limit`
 * or the range is not finite. A home typed 1e13 m high puts the view's ENU corners where
 * adding a step no longer changes the number, and a plain loop froze the page.
 */
export function gridValues(lo, hi, step, limit = 2000) {
  if (!(Number.isFinite(lo) && Number.isFinite(hi) && step > 0) || (hi - lo) / step > limit) return [];
  const values = [];
  for (let k = Math.ceil(lo / step); k * step <= hi; k += 1) values.push(k * step);
  return values;
}

function metresPerPixel(map) {
  const c = map.getCenter();
  return (156543.03392 * Math.cos((c.lat * Math.PI) / 180)) / 2 ** map.getZoom();
}

/** Canvas tiles with grid lines every `minor`/`major` metres east and north of home. */
const GridLayer = L.GridLayer.extend({
  initialize(getHome, options) {
    this.getHome = getHome;
    L.setOptions(this, options);
  },
  createTile(coords) {
    const tile = document.createElement("canvas");
    const size = this.getTileSize();
    const ratio = window.devicePixelRatio || 1;
    tile.width = size.x * ratio;
    tile.height = size.y * ratio;
    const ctx = tile.getContext("2d");
    ctx.scale(ratio, ratio);
    const map = this._map;
    const home = this.getHome();
    const plane = tangentPlane(home);
    const z = coords.z;
    const nw = coords.scaleBy(size);
    const se = nw.add(size);
    const a = map.unproject(nw, z);
    const b = map.unproject(se, z);
    const [e0, n1] = plane.toEnu(a.lat, a.lng);
    const [e1, n0] = plane.toEnu(b.lat, b.lng);
    const mpp = (e1 - e0) / size.x;
    const { minor, major } = gridSpacing(mpp);
    const eMid = (e0 + e1) / 2;
    const nMid = (n0 + n1) / 2;
    const line = (value, vertical) => {
      const isAxis = Math.abs(value) < 1e-6;
      const isMajor = Math.abs(value / major - Math.round(value / major)) < 1e-6;
      ctx.strokeStyle = isAxis ? "rgba(37, 99, 235, 0.45)" : isMajor ? "rgba(30, 41, 59, 0.20)" : "rgba(30, 41, 59, 0.07)";
      ctx.lineWidth = isAxis ? 1.5 : 1;
      ctx.beginPath();
      if (vertical) {
        const [lat, lon] = plane.toLatLng(value, nMid);
        const x = map.project(L.latLng(lat, lon), z).x - nw.x;
        ctx.moveTo(Math.round(x) + 0.5, 0);
        ctx.lineTo(Math.round(x) + 0.5, size.y);
      } else {
        const [lat, lon] = plane.toLatLng(eMid, value);
        const y = map.project(L.latLng(lat, lon), z).y - nw.y;
        ctx.moveTo(0, Math.round(y) + 0.5);
        ctx.lineTo(size.x, Math.round(y) + 0.5);
      }
      ctx.stroke();
    };
    for (const e of gridValues(e0, e1, minor)) line(e, true);
    for (const n of gridValues(n0, n1, minor)) line(n, false);
    return tile;
  },
});

function label(value, positive, negative) {
  if (Math.abs(value) < 1e-6) return "0";
  const text = Math.abs(value) >= 1000 ? `${Math.abs(value) / 1000} km` : `${Math.abs(value)} m`;
  return `${text} ${value > 0 ? positive : negative}`;
}

export class MapView {
  constructor(element, { serverTiles = null, serverInfo = null } = {}) {
    this.element = element;
    this.home = null;
    this.serverTiles = serverTiles;
    this.serverInfo = serverInfo;
    this.map = L.map(element, {
      zoomControl: true,
      maxZoom: 22,
      minZoom: 3,
      zoomSnap: 0.25,
      zoomDelta: 0.5,
      wheelPxPerZoomLevel: 90,
      doubleClickZoom: false, // a double click is two clicks of the editor
      attributionControl: true,
      preferCanvas: false,
    });
    this.map.attributionControl.setPrefix(false);
    this.map.setView([0, 0], 3); // until a mission says where home is
    this.map.createPane("gridPane").style.zIndex = 250; // above tiles (200), below paths (400)
    this.map.getPane("gridPane").style.pointerEvents = "none";
    this.grid = new GridLayer(() => this.home || { latitude_deg: 0, longitude_deg: 0 }, {
      pane: "gridPane",
      maxZoom: 22,
      updateWhenZooming: false,
    });
    this.grid.addTo(this.map);
    L.control.scale({ metric: true, imperial: false, maxWidth: 160, position: "bottomright" }).addTo(this.map);

    this.axes = h("div", { class: "grid-axes" });
    element.append(this.axes);
    this.readout = h("div", { class: "map-readout" }, "");
    element.append(this.readout);
    this.map.on("move zoom resize", () => this.drawAxes());
    this.map.on("mousemove", (e) => this.showCursor(e.latlng));
    this.map.on("mouseout", () => (this.readout.textContent = ""));

    this.tileLayer = null;
    this.tileErrors = 0;
    this.applyTiles();
  }

  setHome(home) {
    const moved =
      !this.home || this.home.latitude_deg !== home.latitude_deg || this.home.longitude_deg !== home.longitude_deg;
    this.home = { ...home };
    if (moved) {
      this.grid.redraw();
      this.drawAxes();
    }
  }

  /** Labels of the major grid lines along the top and left edges of the view. */
  drawAxes() {
    fill(this.axes);
    if (!this.home || !this.map._loaded) return;
    const plane = tangentPlane(this.home);
    const bounds = this.map.getBounds();
    const [e0, n0] = plane.toEnu(bounds.getSouth(), bounds.getWest());
    const [e1, n1] = plane.toEnu(bounds.getNorth(), bounds.getEast());
    const { major } = gridSpacing(metresPerPixel(this.map));
    const size = this.map.getSize();
    // A label never sits on a mission item: the items matter, the label can go.
    const points = (this.obstacles ? this.obstacles() : []).map((ll) => this.map.latLngToContainerPoint(ll));
    const clear = (x, y, halfWidth) => !points.some((p) => Math.abs(p.x - x) < halfWidth + 16 && Math.abs(p.y - y) < 20);
    for (const e of gridValues(e0, e1, major)) {
      const [lat, lon] = plane.toLatLng(e, 0);
      const x = this.map.latLngToContainerPoint([lat, lon]).x;
      if (x < 40 || x > size.x - 40 || !clear(x, size.y - 12, 30)) continue;
      this.axes.append(h("span", { class: "axis-label axis-x", style: `left:${x}px` }, label(e, "E", "W")));
    }
    for (const n of gridValues(n0, n1, major)) {
      const [lat, lon] = plane.toLatLng(0, n);
      const y = this.map.latLngToContainerPoint([lat, lon]).y;
      if (y < 70 || y > size.y - 40 || !clear(82, y, 30)) continue;
      this.axes.append(h("span", { class: "axis-label axis-y", style: `top:${y}px` }, label(n, "N", "S")));
    }
  }

  showCursor(latlng) {
    if (!this.home) return;
    const [e, n] = tangentPlane(this.home).toEnu(latlng.lat, latlng.lng);
    this.readout.textContent = `E ${e.toFixed(1)} m  N ${n.toFixed(1)} m  ·  ${latlng.lat.toFixed(6)}, ${latlng.lng.toFixed(6)}`;
  }

  // -------------------------------------------------------------------- tiles
  /**
   * The tile presets: "grid only", each source the server's tile proxy offers (its
   * `tile_sources`, or the one `tiles` of an older server), and a custom template.
   * Sources on the server are same-origin: cached for the field, behind its token.
   */
  presets() {
    const info = this.serverInfo || {};
    const sources = Array.isArray(info.tile_sources)
      ? info.tile_sources
      : this.serverTiles ? [{ name: "default", url: this.serverTiles.url, attribution: this.serverTiles.attribution }] : [];
    const out = [{ id: "none", label: "Grid only", url: "" }];
    for (const src of sources) {
      out.push({
        id: `server:${src.name}`,
        label: `${SOURCE_LABELS[src.name] || src.name}${src.online === false ? " (cached tiles only)" : ""}`,
        url: src.url,
        attribution: src.attribution || SOURCE_ATTRIBUTION[src.name] || "",
      });
    }
    return out;
  }

  /** The tile source: this browser's choice, else the server's first, else none. */
  tileConfig() {
    let stored = null;
    try {
      stored = JSON.parse(localStorage.getItem(TILE_KEY) || "null");
    } catch {
      // a damaged setting is no setting
    }
    const presets = this.presets();
    const grid = !stored || stored.grid !== false;
    if (stored && typeof stored.preset === "string") {
      if (stored.preset === "custom") return { preset: "custom", url: stored.url || "", attribution: stored.attribution || "", grid };
      const p = presets.find((x) => x.id === stored.preset);
      if (p) return { preset: p.id, url: p.url, attribution: p.attribution || "", grid };
    } else if (stored && typeof stored.url === "string") {
      return { preset: stored.url ? "custom" : "none", url: stored.url, attribution: stored.attribution || "", grid }; // older setting
    }
    const first = presets[1];
    return first ? { preset: first.id, url: first.url, attribution: first.attribution || "", grid } : { preset: "none", url: "", attribution: "", grid };
  }

  storeTiles(choice) {
    localStorage.setItem(TILE_KEY, JSON.stringify(choice));
    this.applyTiles();
  }

  applyTiles() {
    if (this.tileLayer) {
      this.tileLayer.remove();
      this.tileLayer = null;
    }
    const { url, attribution, grid, preset } = this.tileConfig();
    this.element.classList.toggle("has-tiles", Boolean(url));
    this.element.dataset.tiles = preset;
    // The metric grid is an overlay: on by default, off only over imagery.
    const showGrid = grid || !url;
    if (showGrid && !this.map.hasLayer(this.grid)) this.grid.addTo(this.map);
    if (!showGrid && this.map.hasLayer(this.grid)) this.grid.remove();
    this.axes.hidden = !showGrid;
    if (!url) return;
    this.tileErrors = 0;
    this.tileLayer = L.tileLayer(url, {
      maxNativeZoom: 19,
      maxZoom: 22,
      errorTileUrl: BLANK_TILE, // offline or unknown tile: blank, the grid shows through
      attribution: attribution || "",
      crossOrigin: false,
    });
    this.tileLayer.on("tileerror", () => {
      this.tileErrors += 1;
    });
    this.tileLayer.addTo(this.map);
  }

  /** The Map… menu: presets, the metric grid overlay, a custom template. */
  async configureTiles() {
    const current = this.tileConfig();
    const presets = this.presets();
    const radios = presets.map((p) =>
      h("label", { class: "preset" },
        h("input", { type: "radio", name: "tile-preset", value: p.id, checked: p.id === current.preset }),
        h("span", {}, p.label)));
    const customRadio = h("input", { type: "radio", name: "tile-preset", value: "custom", checked: current.preset === "custom" });
    const url = h("input", {
      type: "text",
      class: "dialog-input",
      value: current.preset === "custom" ? current.url : "",
      placeholder: "https://…/{z}/{x}/{y}.png",
      spellcheck: false,
      oninput: () => (customRadio.checked = true),
    });
    const attribution = h("input", { type: "text", class: "dialog-input", value: current.preset === "custom" ? current.attribution || "" : "" });
    const grid = h("input", { type: "checkbox", name: "grid", checked: current.grid });
    const serverOffers = presets.length > 1;
    const body = h("div", { class: "tile-presets" },
      h("div", { class: "preset-list" }, radios,
        h("label", { class: "preset" }, customRadio, h("span", {}, "Custom XYZ template (fetched by this browser, not cached)"))),
      h("label", { class: "dialog-field" }, h("span", {}, "Template with {z}, {x}, {y}"), url),
      h("label", { class: "dialog-field" }, h("span", {}, "Attribution"), attribution),
      h("label", { class: "dialog-check" }, grid, h("span", {}, "Metric grid over the imagery")),
      serverOffers
        ? h("p", { class: "muted" }, "The server's sources go through its tile cache: every tile seen online is kept for the field.")
        : h("p", { class: "muted" },
            "This server offers no tiles. Start it with --tiles (e.g. --tiles osm=https://tile.openstreetmap.org/{z}/{x}/{y}.png, " +
            "and a satellite XYZ template as --tiles satellite=URL) and they appear here, cached for offline use."),
    );
    const choice = await dialog({
      title: "Map imagery",
      body,
      buttons: [
        { label: "Cancel", value: null },
        { label: "Use", value: "save", kind: "primary" },
      ],
    });
    if (choice === null) return;
    const picked = (body.querySelector("input[name=tile-preset]:checked") || {}).value || "none";
    if (picked === "custom") {
      const text = url.value.trim();
      if (!/\{z\}/.test(text) || !/\{x\}/.test(text) || !/\{y\}/.test(text)) {
        toast("A tile template needs {z}, {x} and {y}", "error");
        return;
      }
      this.storeTiles({ preset: "custom", url: text, attribution: attribution.value.trim(), grid: grid.checked });
    } else this.storeTiles({ preset: picked, grid: grid.checked });
  }

  invalidate() {
    this.map.invalidateSize({ pan: false });
    this.drawAxes();
  }
}
