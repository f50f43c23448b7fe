// Stored missions: list, open, new, save, rename, delete, import and export.
//
// Opening another mission, starting a new one or importing over unsaved changes asks
// first; closing or reloading the page with unsaved changes makes the browser ask.

import { ApiError, api, problemText } from "./api.js";
import { emptyMission } from "./draft.js";
import { confirmDialog, dialog, fill, fmtTime, h, promptDialog, toast } from "./ui.js";

const IMPORT_TYPES = [".plan", ".waypoints", ".txt", ".json"];
const PENCIL = "M11.5 2.5l2 2-8 8H3.5v-2z";
const TRASH = "M3 4.5h10M6.5 4.5V3h3v1.5M4.5 4.5l.7 9h5.6l.7-9";

function icon(d) {
  const svg = document.createElementNS("http://www.w3.org/2000/svg", "svg");
  svg.setAttribute("viewBox", "0 0 16 16");
  svg.setAttribute("width", "14");
  svg.setAttribute("height", "14");
  const path = document.createElementNS("http://www.w3.org/2000/svg", "path");
  path.setAttribute("d", d);
  path.setAttribute("fill", "none");
  path.setAttribute("stroke", "currentColor");
  path.setAttribute("stroke-width", "1.4");
  path.setAttribute("stroke-linejoin", "round");
  svg.append(path);
  return svg;
}

/** A mission the server loaded as an example, unchanged since (its summary's source). */
export function isExample(summary) {
  return Boolean(summary && typeof summary.source === "string" && summary.source.startsWith("example:"));
}

export class Library extends EventTarget {
  constructor(draft, { listEl, errorEl, mapView }) {
    super();
    this.draft = draft;
    this.listEl = listEl;
    this.errorEl = errorEl;
    this.mapView = mapView;
    this.missions = [];
    window.addEventListener("beforeunload", (e) => {
      if (!this.draft.dirty) return;
      e.preventDefault();
      e.returnValue = ""; // the browser shows its own "leave the page?" question
    });
  }

  async refresh() {
    try {
      this.missions = await api.get("/api/missions");
    } catch (err) {
      toast(`Missions could not be listed: ${err.message}`, "error");
    }
    this.render();
    // What is shown of the open mission (its example badge) follows its summary.
    this.dispatchEvent(new CustomEvent("listed"));
    return this.missions;
  }

  /** The summary of the open mission (null when unsaved). */
  current() {
    return this.missions.find((m) => m.id === this.draft.id) || null;
  }

  /** Scroll the open mission's row into view (after an import or an open). */
  revealCurrent() {
    const row = this.listEl.querySelector(".mission-row.current");
    if (row) row.scrollIntoView({ block: "nearest" });
  }

  render() {
    const current = this.draft.id;
    fill(this.listEl,
      ...this.missions.map((m) =>
        h(
          "li",
          {
            class: `mission-row${m.id === current ? " current" : ""}`,
            dataset: { id: String(m.id), name: m.name },
            onclick: (e) => {
              if (e.target.closest("button")) return;
              this.open(m.id);
            },
            title: `Revision ${m.revision}, saved ${fmtTime(m.updated_at)}`,
          },
          h("div", { class: "mission-main" },
            h("span", { class: "mission-name" }, m.name, isExample(m) ? h("span", { class: "example-badge", title: `An example the server loaded (${m.source.slice(8)}); saving it makes it yours` }, "example") : null),
            h("span", { class: "mission-meta" },
              `${m.waypoints} wp · ${m.loiters} loiter${m.loiters === 1 ? "" : "s"}${m.loops ? " · loops" : ""} · r${m.revision}`)),
          h("div", { class: "row-actions" },
            h("button", {
              class: "icon-btn",
              title: "Rename",
              "aria-label": `Rename ${m.name}`,
              dataset: { action: "rename" },
              onclick: () => this.rename(m),
            }, icon(PENCIL)),
            h("button", {
              class: "icon-btn danger",
              title: "Delete",
              "aria-label": `Delete ${m.name}`,
              dataset: { action: "delete" },
              onclick: () => this.remove(m),
            }, icon(TRASH))),
        ),
      ),
    );
    if (!this.missions.length) this.listEl.append(h("li", { class: "empty-note" }, "No missions yet: draw one, or import a file."));
  }

  /** True when it is fine to replace the draft (nothing unsaved, or the user agrees). */
  async mayDiscard(action) {
    if (!this.draft.dirty) return true;
    const name = this.draft.mission.name;
    const choice = await dialog({
      title: "Unsaved changes",
      body: `“${name}” has changes that are not saved. ${action} anyway?`,
      buttons: [
        { label: "Cancel", value: "cancel" },
        { label: "Discard changes", value: "discard", kind: "danger" },
        { label: "Save first", value: "save", kind: "primary" },
      ],
    });
    if (choice === "save") return this.save();
    return choice === "discard";
  }

  async open(id, { ask = true } = {}) {
    if (ask && id === this.draft.id && !this.draft.dirty) return true;
    if (ask && !(await this.mayDiscard("Open another mission"))) return false;
    try {
      const m = await api.get(`/api/missions/${id}`);
      this.draft.load({ id: m.id, revision: m.revision, mission: m.mission });
      this.render();
      this.dispatchEvent(new CustomEvent("opened", { detail: m }));
      return true;
    } catch (err) {
      toast(`Mission ${id} could not be opened: ${err.message}`, "error");
      return false;
    }
  }

  async newMission() {
    if (!(await this.mayDiscard("Start a new mission"))) return;
    const c = this.mapView.map.getCenter();
    const home = { latitude_deg: Math.round(c.lat * 1e7) / 1e7, longitude_deg: Math.round(c.lng * 1e7) / 1e7, altitude_amsl_m: this.draft.mission.home.altitude_amsl_m };
    this.draft.load({ mission: emptyMission(home) });
    this.render();
    this.dispatchEvent(new CustomEvent("opened", { detail: null }));
    toast("New mission: home is at the map's centre (drag H to move it). Click to add waypoints.");
  }

  /** Save the draft (a new mission, or a new revision); true when saved. */
  async save() {
    const d = this.draft;
    const body = d.body();
    try {
      let saved;
      if (d.id === null) {
        saved = await api.post("/api/missions", body);
      } else {
        try {
          saved = await api.put(`/api/missions/${d.id}?expected_revision=${d.revision}`, body);
        } catch (err) {
          if (!(err instanceof ApiError) || (err.status !== 409 && err.status !== 404)) throw err;
          saved = await this.resolveConflict(err, body);
          if (!saved) return false;
        }
      }
      d.markSaved(saved.id, saved.revision, saved.mission);
      await this.refresh();
      this.dispatchEvent(new CustomEvent("saved", { detail: saved }));
      toast(`Saved “${saved.name}” (revision ${saved.revision})`, "ok");
      return true;
    } catch (err) {
      this.showError("Not saved", err);
      return false;
    }
  }

  async resolveConflict(err, body) {
    const gone = err.status === 404;
    const choice = await dialog({
      title: gone ? "Mission deleted elsewhere" : "Changed elsewhere",
      body: gone
        ? "This mission was deleted since you opened it. Save your version as a new mission?"
        : `“${body.name}” was saved from somewhere else since you opened it (${err.message}).`,
      buttons: [
        { label: "Cancel", value: null },
        { label: "Save as new mission", value: "new" },
        ...(gone ? [] : [{ label: "Overwrite", value: "overwrite", kind: "danger" }]),
      ],
    });
    if (choice === "new") return api.post("/api/missions", body);
    if (choice === "overwrite") {
      // A replacing write names what it replaces: the newest revision, on purpose.
      const latest = await api.get(`/api/missions/${this.draft.id}`);
      return api.put(`/api/missions/${this.draft.id}?expected_revision=${latest.revision}`, body);
    }
    return null;
  }

  async rename(m) {
    const name = await promptDialog("Rename mission", "Name", m.name);
    if (!name || name === m.name) return;
    try {
      const stored = await api.get(`/api/missions/${m.id}`);
      const saved = await api.put(`/api/missions/${m.id}?expected_revision=${stored.revision}`, { ...stored.mission, name });
      if (this.draft.id === m.id && this.draft.revision !== stored.revision) {
        // Saved from somewhere else since this draft was opened: the draft takes the name
        // but keeps the revision it was opened at, so that its Save still meets the
        // other save ("Changed elsewhere") instead of passing over it unseen.
        this.draft.mission.name = name;
        this.draft.emit("change", {});
      } else if (this.draft.id === m.id) {
        // The stored name changes; other unsaved edits stay unsaved.
        const wasDirty = this.draft.dirty;
        this.draft.revision = saved.revision;
        const base = JSON.parse(this.draft.baseline);
        base.name = name;
        this.draft.baseline = JSON.stringify(wasDirty ? base : saved.mission);
        this.draft.mission.name = name;
        this.draft.emit("change", { saved: true });
      }
      await this.refresh();
      toast(`Renamed to “${name}”`, "ok");
    } catch (err) {
      this.showError("Not renamed", err);
    }
  }

  async remove(m) {
    const ok = await confirmDialog("Delete mission", `Delete “${m.name}”? Flights that flew it keep their copy.`, "Delete", "danger");
    if (!ok) return;
    try {
      await api.del(`/api/missions/${m.id}`);
      if (this.draft.id === m.id) {
        // Keep what is on screen, as an unsaved mission: one Save brings it back.
        const mission = this.draft.body();
        this.draft.load({ mission });
        toast("Deleted. What you see is now an unsaved copy.", "info", 5000);
      } else toast(`Deleted “${m.name}”`, "ok");
      await this.refresh();
    } catch (err) {
      this.showError("Not deleted", err);
    }
  }

  // ------------------------------------------------------------ import/export
  /** Import a File; on success the new mission is opened. */
  async importFile(file) {
    this.clearError();
    const suffix = file.name.includes(".") ? file.name.slice(file.name.lastIndexOf(".")).toLowerCase() : "";
    if (!IMPORT_TYPES.includes(suffix)) {
      this.showError(`Could not import ${file.name}`, new Error(`${file.name}: not a mission file (expected ${IMPORT_TYPES.join(", ")})`));
      return false;
    }
    if (!(await this.mayDiscard(`Import ${file.name}`))) return false;
    try {
      const text = await file.text();
      // The same file twice is one mission: the server answers the one it made.
      const known = new Set(this.missions.map((m) => m.id));
      const created = await api.post(`/api/missions/import?reuse=true&filename=${encodeURIComponent(file.name)}`, text, {
        headers: { "content-type": "text/plain; charset=utf-8" },
      });
      this.draft.load({ id: created.id, revision: created.revision, mission: created.mission });
      await this.refresh();
      this.revealCurrent();
      this.dispatchEvent(new CustomEvent("opened", { detail: created }));
      if (known.has(created.id)) toast(`${file.name} is already imported as “${created.name}”: opened it`, "info", 5000);
      else toast(`Imported ${file.name} as “${created.name}”`, "ok");
      // Take-off, land, RTL, speed changes...: kept for export, not flown by this planner.
      const kept = (created.mission.kept || {}).items || [];
      if (kept.length) toast(`Kept from ${file.name}, not flown here (skipped in flight, exported back): ${kept.map((k) => k.label).join(", ")}`, "info", 9000);
      return true;
    } catch (err) {
      if (await this.openAsDraft(file, err)) return false;
      this.showError(`Could not import ${file.name}`, err);
      return false;
    }
  }

  /** A file refused for what it asks of the aircraft (a climb too steep, loiters too
   *  close) is opened as an unsaved draft to fix, its problems shown: true if it was. */
  async openAsDraft(file, err) {
    if (err.status !== 422 || !(err.problems || []).some((p) => p.item !== null && p.item !== undefined)) return false;
    let draft;
    try {
      draft = await api.post(`/api/missions/import/draft?filename=${encodeURIComponent(file.name)}`, await file.text(), {
        headers: { "content-type": "text/plain; charset=utf-8" },
      });
    } catch {
      return false;
    }
    if (!draft.problems.length) return false;
    this.draft.load({ mission: draft.mission });
    this.render();
    this.dispatchEvent(new CustomEvent("opened", { detail: null }));
    this.showError(`${file.name} cannot be flown as written: opened as a draft, not saved. Fix it and save.`, err);
    return true;
  }

  async exportAs(format) {
    const d = this.draft;
    if (d.id === null || d.dirty) {
      const ok = await confirmDialog("Save before exporting", "Export writes the saved mission. Save your changes first?", "Save and export");
      if (!ok || !(await this.save())) return;
    }
    try {
      const response = await api.get(`/api/missions/${d.id}/export?format=${format}`, { raw: true });
      const blob = await response.blob();
      const match = /filename="([^"]+)"/.exec(response.headers.get("content-disposition") || "");
      const name = match ? match[1] : `mission.${format}`;
      const url = URL.createObjectURL(blob);
      const a = h("a", { href: url, download: name, style: "display:none" });
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(url), 10000);
    } catch (err) {
      this.showError("Export failed", err);
    }
  }

  /** Drag a file anywhere on the page to import it. */
  enableDrop(target, overlay) {
    let depth = 0;
    const hasFiles = (e) => [...(e.dataTransfer?.types || [])].includes("Files");
    target.addEventListener("dragenter", (e) => {
      if (!hasFiles(e)) return;
      e.preventDefault();
      depth += 1;
      overlay.hidden = false;
    });
    target.addEventListener("dragover", (e) => {
      if (!hasFiles(e)) return;
      e.preventDefault();
      e.dataTransfer.dropEffect = "copy";
    });
    target.addEventListener("dragleave", () => {
      depth = Math.max(0, depth - 1);
      if (!depth) overlay.hidden = true;
    });
    target.addEventListener("drop", (e) => {
      if (!hasFiles(e)) return;
      e.preventDefault();
      depth = 0;
      overlay.hidden = true;
      const file = e.dataTransfer.files[0];
      if (file) this.importFile(file);
    });
  }

  // ------------------------------------------------------------------ errors
  showError(title, err) {
    const problems = err.problems || [];
    fill(this.errorEl,
      h("div", { class: "error-head" }, h("strong", {}, title), h("button", { class: "icon-btn", title: "Dismiss", onclick: () => this.clearError() }, "×")),
      h("div", { class: "error-detail" }, err.message),
      problems.length > 1 ? h("ul", {}, problems.map((p) => h("li", {}, problemText(p)))) : null,
    );
    this.errorEl.hidden = false;
  }

  clearError() {
    this.errorEl.hidden = true;
    fill(this.errorEl);
  }
}
