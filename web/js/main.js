// The ground station's page: Plan (mission editor), Fly, History. Wires the parts.

import { api } from "./api.js";
import { CampaignsView } from "./campaigns.js";
import { Draft, minLoiterRadiusM, useSettingsDefaults } from "./draft.js";
import { Editor, renderInspector } from "./editor.js";
import { FlyView } from "./fly.js";
import { kappaOfBank, turnSpeedMS, useGravity } from "./geo.js";
import { HistoryView } from "./history.js";
import { Library, isExample } from "./library.js";
import { MapView } from "./mapview.js";
import { Preview } from "./preview.js";
import { AltitudeProfile } from "./profile.js";
import { Telemetry } from "./telemetry.js";
import { $, $$, fill, fmt, h, numberOf, toast } from "./ui.js";

const VIEWS = ["plan", "fly", "history", "campaigns"];
const LAST_MISSION_KEY = "gcs.mission";

async function boot() {
  let serverInfo = { scene_url: "/viser/", telemetry_url: "/ws/telemetry" };
  try {
    serverInfo = await api.get("/api/server");
  } catch (err) {
    toast(err.message, "error");
  }
  useSettingsDefaults(serverInfo.settings_defaults);
  useGravity(serverInfo.gravity_m_s2);
  const mapView = new MapView($("#map"), { serverTiles: serverInfo.tiles || null, serverInfo });
  const draft = new Draft();
  const editor = new Editor(mapView, draft);
  const preview = new Preview(mapView, draft, $("#feasibility"));
  const library = new Library(draft, { listEl: $("#mission-list"), errorEl: $("#library-error"), mapView });
  const telemetry = new Telemetry(serverInfo.telemetry_url || "/ws/telemetry");
  const fly = new FlyView({ mapView, draft, telemetry, library, serverInfo });
  const historyView = new HistoryView();
  const campaigns = new CampaignsView({
    openFlight: (id) => {
      historyView.selected = id;
      location.hash = "#history";
    },
  });
  preview.addEventListener("problems", (e) => editor.setProblems(e.detail));
  // The altitude profile: the path's with each preview, the items' at once on an edit.
  const planProfile = new AltitudeProfile($("#plan-profile"));
  // Its items from the draft as it is now: an answer to an older draft (one still in
  // flight when the operator edited) must not put the edited altitudes back.
  preview.addEventListener("result", (e) => planProfile.setPlan(e.detail.result, e.detail.settings, draft.mission));
  draft.addEventListener("change", (e) => {
    if (!e.detail.saved) planProfile.setItems(draft.mission, performance.now());
  });

  // For the browser console and the tests: the live objects of the page.
  window.gcs = { map: mapView.map, mapView, draft, editor, preview, library, fly, history: historyView, campaigns, telemetry, planProfile };

  bindPlanPanel(draft, library, editor, mapView, preview);
  bindTopbar(draft, telemetry, fly, library);
  bindDrawers();
  library.enableDrop(document.body, $("#drop-overlay"));

  let currentView = null;
  const hashParams = () => new URLSearchParams(location.hash.slice(1).replace(/^([a-z]+)(?=&|$)/, "view=$1"));
  const route = () => {
    const view = VIEWS.includes(hashParams().get("view")) ? hashParams().get("view") : "plan";
    if (view === currentView) return;
    currentView = view;
    document.body.dataset.view = view;
    for (const tab of $$("[data-tab]")) tab.classList.toggle("active", tab.dataset.tab === view);
    document.body.classList.remove("drawer-left", "drawer-right");
    editor.setEditable(view === "plan");
    editor.setVisible(view === "plan");
    preview.setVisible(view === "plan");
    fly.show(view === "fly");
    if (view === "history") historyView.refresh();
    campaigns.show(view === "campaigns");
    requestAnimationFrame(() => mapView.invalidate());
  };
  window.addEventListener("hashchange", route);
  route();

  // The open mission is in the address (a reload keeps it) and remembered for next time.
  const remember = () => {
    const view = currentView || "plan";
    const hash = draft.id !== null ? `#${view}&mission=${draft.id}` : `#${view}`;
    if (location.hash !== hash) window.history.replaceState(null, "", hash);
    for (const tab of $$("[data-tab]")) tab.setAttribute("href", draft.id !== null ? `#${tab.dataset.tab}&mission=${draft.id}` : `#${tab.dataset.tab}`);
    if (draft.id !== null) localStorage.setItem(LAST_MISSION_KEY, String(draft.id));
  };
  await library.refresh();
  const wanted = Number(hashParams().get("mission") || localStorage.getItem(LAST_MISSION_KEY));
  const first = library.missions.find((m) => m.id === wanted) || library.missions[0];
  if (first) await library.open(first.id, { ask: false });
  else draft.load({ mission: draft.body() });
  editor.fit();
  library.addEventListener("opened", () => {
    editor.fit();
    library.revealCurrent();
  });
  library.revealCurrent();
  draft.addEventListener("load", remember);
  draft.addEventListener("saved", remember);
  window.addEventListener("hashchange", remember);
  remember();
  document.body.classList.add("ready");
}

/** Below about 1100 px the side panels are drawers: a button opens one, Escape closes. */
function bindDrawers() {
  const body = document.body;
  const set = (side) => {
    body.classList.remove("drawer-left", "drawer-right");
    if (side) body.classList.add(`drawer-${side}`);
    for (const b of $$(".drawer-toggle")) b.setAttribute("aria-expanded", String(b.dataset.drawer === side));
    $("#drawer-scrim").hidden = !side;
    requestAnimationFrame(() => window.dispatchEvent(new Event("resize")));
  };
  for (const b of $$(".drawer-toggle")) {
    b.addEventListener("click", (e) => {
      e.stopPropagation();
      set(body.classList.contains(`drawer-${b.dataset.drawer}`) ? null : b.dataset.drawer);
    });
  }
  $("#drawer-scrim").addEventListener("click", () => set(null));
  document.addEventListener("keydown", (e) => {
    if (e.key === "Escape" && (body.classList.contains("drawer-left") || body.classList.contains("drawer-right")) && !document.querySelector(".overlay")) set(null);
  });
  window.matchMedia("(min-width: 1100px)").addEventListener("change", (e) => e.matches && set(null));
}

function bindTopbar(draft, telemetry, fly, library) {
  const title = $("#mission-title");
  const renderTitle = () => {
    const summary = library.current();
    const example = isExample(summary) && !draft.dirty;
    fill(title,
      h("span", { class: "title-name" }, draft.mission.name),
      example ? h("span", { class: "example-badge", title: "An example mission the server loaded; save it to make it yours" }, "example") : null,
      draft.id !== null ? h("span", { class: "muted" }, ` · r${draft.revision}`) : h("span", { class: "muted" }, " · never saved"),
      draft.dirty ? h("span", { class: "dirty", title: "Unsaved changes" }, " ● unsaved") : null,
    );
    document.title = `${draft.dirty ? "● " : ""}${draft.mission.name} — Ground station`;
  };
  draft.addEventListener("change", renderTitle);
  draft.addEventListener("saved", renderTitle);
  draft.addEventListener("load", renderTitle);
  library.addEventListener("opened", renderTitle);
  library.addEventListener("listed", renderTitle);
  renderTitle();
  const serverPill = $("#server-pill");
  const vehiclePill = $("#vehicle-pill");
  setInterval(() => {
    const age = telemetry.serverAge();
    const ok = telemetry.open && age < 3;
    serverPill.textContent = ok ? "server ● live" : telemetry.open ? `server: silent ${fmt(age, 0)} s` : "server link lost";
    serverPill.className = `pill ${ok ? "pill-live" : "pill-lost"}`;
    const st = telemetry.lastStatus;
    const fresh = fly.freshness();
    if (!st) vehiclePill.textContent = "vehicle —";
    else if (!st.vehicle.connected) vehiclePill.textContent = "no vehicle";
    else {
      const flight = st.flight ? ` · ${st.flight.state}` : "";
      vehiclePill.textContent = `${st.vehicle.spec}${flight}`;
    }
    vehiclePill.className = `pill ${st && st.vehicle.error ? "pill-lost" : st && st.flight ? `pill-${fresh.state}` : "pill-idle"}`;
  }, 500);
}

function bindPlanPanel(draft, library, editor, mapView, preview) {
  const form = $("#settings-form");
  const inputs = Object.fromEntries([...form.elements].filter((e) => e.name).map((e) => [e.name, e]));

  const renderSettings = () => {
    const m = draft.mission;
    const s = m.settings;
    const set = (name, value) => {
      const el = inputs[name];
      if (el && document.activeElement !== el) el.value = value ?? "";
    };
    set("name", m.name);
    for (const k of ["cruise_airspeed_m_s", "bank_limit_deg", "kappa_max", "replan_rate_hz", "loop_repeat", "degree"]) set(k, s[k]);
    set("plan_wind_m_s", s.plan_wind_m_s ?? 0);
    set("home_latitude_deg", m.home.latitude_deg);
    set("home_longitude_deg", m.home.longitude_deg);
    set("home_altitude_amsl_m", m.home.altitude_amsl_m);
    const kb = kappaOfBank(s.bank_limit_deg, turnSpeedMS(s));
    const windy = Number(s.plan_wind_m_s) > 0 ? ` in ${fmt(s.plan_wind_m_s, 1)} m/s of wind` : "";
    fill($("#bank-derived"),
      h("span", {}, `implies κ ≤ ${fmt(kb, 4)} 1/m, loiters r ≥ ${fmt(minLoiterRadiusM(s), 1)} m${windy}`),
    );
    fill($("#kappa-derived"),
      h("span", { class: s.kappa_max > kb + 1e-12 ? "bad" : "" }, `legs bend no tighter than r ${fmt(1 / s.kappa_max, 1)} m`),
      s.kappa_max > kb + 1e-12 ? h("span", { class: "bad" }, " — above what the bank limit allows") : null,
      h("button", {
        type: "button",
        class: "link-btn",
        title: "Set κ max to the bank limit's curvature",
        onclick: () => draft.setSettings({ kappa_max: Math.floor(kb * 1e4) / 1e4 }),
      }, "use bank limit's"),
    );
    const loop = $("#loop-select");
    const options = [h("option", { value: "" }, "stop (final loiter)")];
    m.items.forEach((it, i) => options.push(h("option", { value: String(i) }, `loop to ${i} · ${it.kind}`)));
    fill(loop, ...options);
    loop.value = s.loop_to === null || s.loop_to === undefined ? "" : String(s.loop_to);
    $("#repeat-field").hidden = s.loop_to === null || s.loop_to === undefined;
  };

  form.addEventListener("change", (e) => {
    const el = e.target;
    const name = el.name;
    if (name === "name") {
      const text = el.value.trim();
      if (text) draft.edit((m) => (m.name = text));
      else el.value = draft.mission.name;
      return;
    }
    if (name === "loop_to") {
      draft.setSettings({ loop_to: el.value === "" ? null : Number(el.value) });
      return;
    }
    const x = numberOf(el);
    if (x === null) {
      renderSettings();
      return;
    }
    if (name.startsWith("home_")) {
      const key = name.slice(5);
      draft.edit((m) => (m.home[key] = x));
      return;
    }
    const ints = new Set(["degree", "loop_repeat"]);
    draft.setSettings({ [name]: ints.has(name) ? Math.round(x) : x });
  });

  const renderItems = () => {
    const list = $("#item-list");
    fill(list,
      ...draft.items.map((it, i) =>
        h(
          "li",
          {
            class: `item-row${i === draft.selected ? " selected" : ""}${editor.problems.has(i) ? " bad" : ""}`,
            dataset: { index: String(i), kind: it.kind },
            onclick: () => draft.select(i),
          },
          h("span", { class: `item-num ${it.kind}` }, i),
          h("span", { class: "item-kind" }, it.kind === "loiter" ? `Loiter ${it.radius_m} m ${it.clockwise ? "↻" : "↺"}` : "Waypoint"),
          h("span", { class: "item-alt" }, `${it.altitude_m} m${it.altitude_frame === "amsl" ? " AMSL" : ""}`),
        ),
      ),
    );
    if (!draft.items.length) list.append(h("li", { class: "empty-note" }, "No items: click on the map."));
    $("#btn-undo").disabled = !draft.canUndo;
    $("#btn-redo").disabled = !draft.canRedo;
    $("#btn-save").disabled = !draft.dirty && draft.id !== null;
    $("#btn-save").textContent = !draft.dirty && draft.id !== null ? "Saved ✓" : "Save";
  };
  const renderAll = () => {
    renderSettings();
    renderItems();
    renderInspector($("#inspector"), draft);
  };
  draft.addEventListener("change", (e) => {
    if (e.detail.live) return; // not while dragging: the map is enough
    renderAll();
  });
  draft.addEventListener("select", () => {
    renderItems();
    renderInspector($("#inspector"), draft);
    const row = $("#item-list .selected");
    if (row) row.scrollIntoView({ block: "nearest" });
  });
  draft.addEventListener("saved", renderItems);
  preview.addEventListener("problems", () => {
    renderItems();
    renderInspector($("#inspector"), draft);
  });
  renderAll();

  $("#btn-undo").addEventListener("click", () => draft.undo());
  $("#btn-redo").addEventListener("click", () => draft.redo());
  $("#btn-save").addEventListener("click", () => library.save());
  $("#btn-new").addEventListener("click", () => library.newMission());
  $("#btn-fit").addEventListener("click", () => editor.fit());
  $("#btn-tiles").addEventListener("click", () => mapView.configureTiles());
  $("#import-input").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    e.target.value = "";
    if (file) await library.importFile(file);
  });
  const menu = $("#export-menu");
  $("#btn-export").addEventListener("click", (e) => {
    e.stopPropagation();
    menu.hidden = !menu.hidden;
  });
  document.addEventListener("click", () => (menu.hidden = true));
  menu.addEventListener("click", (e) => {
    const format = e.target.closest("button")?.dataset.format;
    if (format) library.exportAs(format);
  });

  document.addEventListener("keydown", (e) => {
    if (document.body.dataset.view !== "plan") return;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
      e.preventDefault();
      library.save();
      return;
    }
    const t = e.target;
    if (t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement) return;
    if (editor.onKey(e)) e.preventDefault();
  });
}

boot();
