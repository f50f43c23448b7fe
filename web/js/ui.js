// Small DOM helpers, number formats, toasts and modal dialogs (no framework).

/** h("div", {class: "x", onclick: f}, child, "text", ...) -> element. */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      el.className = value;
    } else if (key === "dataset") {
      Object.assign(el.dataset, value);
    } else if (key in el && typeof value !== "string") {
      el[key] = value;
    } else {
      el.setAttribute(key, value === true ? "" : value);
    }
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export const $ = (selector, root = document) => root.querySelector(selector);
export const $$ = (selector, root = document) => [...root.querySelectorAll(selector)];

/** Fixed decimals, or an em dash for a missing or non-finite number. */
export function fmt(x, digits = 1, unit = "") {
  if (x === null || x === undefined || !Number.isFinite(x)) return "—";
  return `${x.toFixed(digits)}${unit ? ` ${unit}` : ""}`;
}

export function fmtDuration(s) {
  if (s === null || s === undefined || !Number.isFinite(s)) return "—";
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  const rest = Math.round(s - 60 * m);
  return `${m} min ${String(rest).padStart(2, "0")} s`;
}

export function fmtLength(m) {
  if (m === null || m === undefined || !Number.isFinite(m)) return "—";
  return m >= 1000 ? `${(m / 1000).toFixed(2)} km` : `${m.toFixed(0)} m`;
}

export function fmtTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, {
    year: "numeric",
    month: "short",
    day: "numeric",
    hour: "2-digit",
    minute: "2-digit",
    second: "2-digit",
  });
}

// ------------------------------------------------------------------------ toasts
let toastBox = null;

/** A short message in the corner; kind "info", "ok" or "error" (errors stay longer). */
export function toast(message, kind = "info", ms = kind === "error" ? 8000 : 3000) {
  if (!toastBox) {
    toastBox = h("div", { class: "toasts", role: "status", "aria-live": "polite" });
    document.body.append(toastBox);
  }
  const el = h(
    "div",
    { class: `toast toast-${kind}` },
    h("span", {}, message),
    h("button", { class: "toast-close", title: "Dismiss", onclick: () => el.remove() }, "×"),
  );
  toastBox.append(el);
  setTimeout(() => el.remove(), ms);
  return el;
}

// ----------------------------------------------------------------------- dialogs
/**
 * A modal dialog. `buttons`: [{label, value, kind}] (kind "primary" or "danger");
 * `body` an element or text; `field`: {label, value} for a text prompt.
 * Resolves with the chosen button's value (null on Escape/cancel), or, with a
 * field, {value, text}.
 */
export function dialog({ title, body, buttons, field, check }) {
  return new Promise((resolve) => {
    const previous = document.activeElement;
    const input = field ? h("input", { type: "text", value: field.value ?? "", class: "dialog-input" }) : null;
    const checkbox = check ? h("input", { type: "checkbox" }) : null;
    const close = (value) => {
      overlay.remove();
      document.removeEventListener("keydown", onKey, true);
      if (previous && previous.focus) previous.focus();
      resolve(field && value !== null ? { value, text: input.value.trim() } : value);
    };
    const buttonEls = buttons.map((b) =>
      h(
        "button",
        {
          class: `btn ${b.kind ? `btn-${b.kind}` : ""}`,
          dataset: { value: String(b.value) },
          onclick: () => close(b.value),
          disabled: Boolean(check && b.needsCheck),
        },
        b.label,
      ),
    );
    if (checkbox) {
      checkbox.addEventListener("change", () => {
        buttons.forEach((b, i) => {
          if (b.needsCheck) buttonEls[i].disabled = !checkbox.checked;
        });
      });
    }
    const box = h(
      "div",
      { class: "dialog", role: "dialog", "aria-modal": "true", "aria-label": title },
      h("h2", {}, title),
      body ? h("div", { class: "dialog-body" }, body) : null,
      input ? h("label", { class: "dialog-field" }, h("span", {}, field.label), input) : null,
      checkbox ? h("label", { class: "dialog-check" }, checkbox, h("span", {}, check)) : null,
      h("div", { class: "dialog-buttons" }, buttonEls),
    );
    const overlay = h("div", { class: "overlay", onclick: (e) => e.target === overlay && close(null) }, box);
    function onKey(e) {
      if (e.key === "Escape") {
        e.preventDefault();
        e.stopPropagation();
        close(null);
      } else if (e.key === "Enter" && input && document.activeElement === input) {
        e.preventDefault();
        const primary = buttons.find((b) => b.kind === "primary") || buttons[0];
        close(primary.value);
      }
      e.stopPropagation();
    }
    document.addEventListener("keydown", onKey, true);
    document.body.append(overlay);
    (input || buttonEls.find((b) => !b.disabled && b.classList.contains("btn-primary")) || buttonEls[0]).focus();
    if (input) input.select();
  });
}

export async function confirmDialog(title, body, okLabel = "OK", kind = "primary") {
  const value = await dialog({
    title,
    body,
    buttons: [
      { label: "Cancel", value: false },
      { label: okLabel, value: true, kind },
    ],
  });
  return value === true;
}

export async function promptDialog(title, label, value) {
  const answer = await dialog({
    title,
    field: { label, value },
    buttons: [
      { label: "Cancel", value: null },
      { label: "OK", value: true, kind: "primary" },
    ],
  });
  return answer && answer.value ? answer.text : null;
}

/** Read a number from an input; null when empty or not a number. */
export function numberOf(input) {
  const text = String(input.value).trim().replace(",", ".");
  if (text === "") return null;
  const x = Number(text);
  return Number.isFinite(x) ? x : null;
}

/** Replace an element's children, skipping null, undefined and false. */
export function fill(el, ...children) {
  el.replaceChildren(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
  return el;
}

/** Append children, skipping null, undefined and false. */
export function add(el, ...children) {
  el.append(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
  return el;
}
