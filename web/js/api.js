// REST calls to the ground-station server (same origin; docs/server.md).
//
// Every failure becomes an ApiError whose message is one readable line: the server's
// `detail` (a 422 names the item and the reason), or what went wrong on the way.

export class ApiError extends Error {
  constructor(status, detail, problems = [], body = null) {
    super(detail);
    this.status = status;
    this.problems = problems;
    this.body = body;
  }
}

async function errorOf(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // not JSON (a proxy's page, a 500 from deep inside): say what we know
  }
  let detail = body && typeof body.detail === "string" ? body.detail : null;
  if (!detail) {
    detail =
      response.status >= 500
        ? `the server failed (HTTP ${response.status}); its log has the details`
        : `HTTP ${response.status} ${response.statusText}`.trim();
  }
  const problems = body && Array.isArray(body.problems) ? body.problems : [];
  return new ApiError(response.status, detail, problems, body);
}

/** fetch with JSON in and out; `body` objects are sent as JSON, strings/Blobs as they are. */
export async function request(method, url, { body, signal, headers = {}, raw = false } = {}) {
  const init = { method, signal, headers: { ...headers } };
  if (body !== undefined) {
    if (typeof body === "string" || body instanceof Blob || body instanceof ArrayBuffer) {
      init.body = body;
    } else {
      init.body = JSON.stringify(body);
      init.headers["content-type"] = "application/json";
    }
  }
  let response;
  try {
    response = await fetch(url, init);
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, "the ground-station server does not answer (is it running?)");
  }
  if (!response.ok) throw await errorOf(response);
  if (raw) return response;
  if (response.status === 204) return null;
  return response.json();
}

export const api = {
  get: (url, opts) => request("GET", url, opts),
  post: (url, body, opts = {}) => request("POST", url, { ...opts, body }),
  put: (url, body, opts = {}) => request("PUT", url, { ...opts, body }),
  del: (url, opts) => request("DELETE", url, opts),
};

/** "item 2 (loiter): radius_m 5 m is below ..." for one problem of a 422. */
export function problemText(p) {
  if (p.item === null || p.item === undefined) return p.reason;
  return `item ${p.item}${p.kind ? ` (${p.kind})` : ""}: ${p.reason}`;
}
