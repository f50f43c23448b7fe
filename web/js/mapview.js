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
const STEPS_M = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000];

/** Grid spacing (minor, major) in metres for a scale in metres per pixel. */
export function gridSpacing(metresPerPixel, minPixels = 14) {
  const minor = STEPS_M.find((s) => s / metresPerPixel >= minPixels) || STEPS_M[STEPS_M.length - 1];
  const lead = minor / 10 ** Math.floor(Math.log10(minor));
  return { minor, major: minor * (lead === 5 ? 2 : 5) };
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
    for (let e = Math.ceil(e0 / minor) * minor; e <= e1; e += minor) line(e, true);
    for (let n = Math.ceil(n0 / minor) * minor; n <= n1; n += minor) line(n, false);
    return tile;
  },
});

function label(value, positive, negative) {
  if (Math.abs(value) < 1e-6) return "0";
  const text = Math.abs(value) >= 1000 ? `${Math.abs(value) / 1000} km` : `${Math.abs(value)} m`;
  return `${text} ${value > 0 ? positive : negative}`;
}

export class MapView {
  constructor(element, { serverTiles = null } = {}) {
    this.element = element;
    this.home = null;
    this.serverTiles = serverTiles;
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
    for (let e = Math.ceil(e0 / major) * major; e <= e1; e += major) {
      const [lat, lon] = plane.toLatLng(e, 0);
      const x = this.map.latLngToContainerPoint([lat, lon]).x;
      if (x < 40 || x > size.x - 40) continue;
      this.axes.append(h("span", { class: "axis-label axis-x", style: `left:${x}px` }, label(e, "E", "W")));
    }
    for (let n = Math.ceil(n0 / major) * major; n <= n1; n += major) {
      const [lat, lon] = plane.toLatLng(0, n);
      const y = this.map.latLngToContainerPoint([lat, lon]).y;
      if (y < 70 || y > size.y - 40) continue;
      this.axes.append(h("span", { class: "axis-label axis-y", style: `top:${y}px` }, label(n, "N", "S")));
    }
  }

  showCursor(latlng) {
    if (!this.home) return;
    const [e, n] = tangentPlane(this.home).toEnu(latlng.lat, latlng.lng);
    this.readout.textContent = `E ${e.toFixed(1)} m  N ${n.toFixed(1)} m  ·  ${latlng.lat.toFixed(6)}, ${latlng.lng.toFixed(6)}`;
  }

  // -------------------------------------------------------------------- tiles
  /** The tile source: this browser's choice, else the server's, else none (grid only). */
  tileConfig() {
    try {
      const stored = JSON.parse(localStorage.getItem(TILE_KEY) || "null");
      if (stored && typeof stored.url === "string") return stored;
    } catch {
      // a damaged setting is no setting
    }
    return this.serverTiles ? { url: this.serverTiles.url || "", attribution: this.serverTiles.attribution || "" } : { url: "", attribution: "" };
  }

  applyTiles() {
    if (this.tileLayer) {
      this.tileLayer.remove();
      this.tileLayer = null;
    }
    const { url, attribution } = this.tileConfig();
    this.element.classList.toggle("has-tiles", Boolean(url));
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

  async configureTiles() {
    const current = this.tileConfig();
    const url = h("input", {
      type: "text",
      class: "dialog-input",
      value: current.url,
      placeholder: "/tiles/{z}/{x}/{y}.png   (empty: grid only)",
      spellcheck: false,
    });
    const attribution = h("input", { type: "text", class: "dialog-input", value: current.attribution || "" });
    const body = h(
      "div",
      {},
      h(
        "p",
        {},
        "An XYZ tile URL template with {z}, {x}, {y} (and optionally {s}). Leave it empty to work on the metric grid alone. ",
        "A tile that cannot be fetched is left blank.",
      ),
      h("label", { class: "dialog-field" }, h("span", {}, "Tile URL"), url),
      h("label", { class: "dialog-field" }, h("span", {}, "Attribution"), attribution),
      this.serverTiles
        ? h("p", { class: "muted" }, `The server offers ${this.serverTiles.url} (cached for offline use).`)
        : h("p", { class: "muted" }, "This server has no tile cache: tiles from another host are fetched directly and are not kept for offline use."),
    );
    const choice = await dialog({
      title: "Map tiles",
      body,
      buttons: [
        { label: "Cancel", value: null },
        { label: "Grid only", value: "none" },
        { label: "Use these tiles", value: "save", kind: "primary" },
      ],
    });
    if (choice === null) return;
    if (choice === "none") {
      localStorage.setItem(TILE_KEY, JSON.stringify({ url: "", attribution: "" }));
    } else {
      const text = url.value.trim();
      if (text && !/\{z\}/.test(text)) {
        toast("A tile URL needs {z}, {x} and {y}", "error");
        return;
      }
      localStorage.setItem(TILE_KEY, JSON.stringify({ url: text, attribution: attribution.value.trim() }));
    }
    this.applyTiles();
  }

  invalidate() {
    this.map.invalidateSize({ pan: false });
    this.drawAxes();
  }
}
