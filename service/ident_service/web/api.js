// The service's HTTP API and websocket from the page: the API key, fetch with it, errors.
//
// The key is kept in sessionStorage (this tab only, gone when it closes) and sent as the
// header X-API-Key; the websocket, which cannot carry headers, takes it as ?api_key=.

const KEY_ITEM = "ident.apiKey";

/** An HTTP error with the service's message (`detail`) and status. */
export class ApiError extends Error {
  constructor(status, detail) {
    super(`${status}: ${detail}`);
    this.status = status;
    this.detail = detail;
  }
}

export function storedKey() {
  return sessionStorage.getItem(KEY_ITEM);
}

export function storeKey(key) {
  if (key) {
    sessionStorage.setItem(KEY_ITEM, key);
  } else {
    sessionStorage.removeItem(KEY_ITEM);
  }
}

/** Whether the service asks for a key (a public route: no request needs it before). */
export async function keyRequired() {
  const response = await fetch("/web/config.json", { cache: "no-store" });
  if (!response.ok) {
    throw new ApiError(response.status, "the page's configuration is missing");
  }
  return (await response.json()).key_required;
}

function headers(extra = {}) {
  const key = storedKey();
  return key ? { ...extra, "X-API-Key": key } : extra;
}

async function failure(response) {
  let detail = response.statusText;
  try {
    const body = await response.json();
    detail = typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail);
  } catch {
    // not JSON: keep the status text
  }
  return new ApiError(response.status, detail);
}

/** `fetch` of a path of the service with the key; an ApiError unless the answer is 2xx. */
export async function request(path, { method = "GET", json, body, accept } = {}) {
  const extra = {};
  if (json !== undefined) {
    extra["Content-Type"] = "application/json";
    body = JSON.stringify(json);
  }
  if (accept) {
    extra.Accept = accept;
  }
  const response = await fetch(path, { method, body, headers: headers(extra) });
  if (!response.ok) {
    throw await failure(response);
  }
  return response;
}

export async function getJSON(path) {
  return (await request(path)).json();
}

/** Every item of a paged list (GET /robots, /logs: `{items, next_cursor}`), page by page. */
export async function getAll(path, limit = 1000) {
  const items = [];
  let cursor = null;
  do {
    const query = new URLSearchParams({ limit: String(limit) });
    if (cursor) {
      query.set("cursor", cursor);
    }
    const page = await getJSON(`${path}?${query}`);
    items.push(...page.items);
    cursor = page.next_cursor ?? null;
  } while (cursor);
  return items;
}

export async function postJSON(path, json) {
  return (await request(path, { method: "POST", json })).json();
}

/** POST a file as the multipart field `file` (POST /logs, POST /robots). */
export async function upload(path, blob, filename) {
  const form = new FormData();
  form.append("file", blob, filename);
  return (await request(path, { method: "POST", body: form })).json();
}

/** A stored log's rows in the stream's order: {columns, width, rows, dt, bytes}. */
export async function logRows(logId, robot, model) {
  const query = new URLSearchParams({ robot, model, format: "binary" });
  const response = await request(`/logs/${encodeURIComponent(logId)}/rows?${query}`);
  const columns = response.headers.get("X-Ident-Columns").split(",").map(decodeURIComponent);
  const bytes = new Uint8Array(await response.arrayBuffer());
  const width = Number(response.headers.get("X-Ident-Row-Width"));
  return {
    columns,
    width,
    rows: bytes.length / (8 * width),
    dt: response.headers.has("X-Ident-Dt") ? Number(response.headers.get("X-Ident-Dt")) : null,
    bytes,
  };
}

/** The websocket URL of `path` on this origin, with the key as ?api_key= when there is one. */
export function websocketURL(path) {
  const url = new URL(path, window.location.href);
  url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
  const key = storedKey();
  if (key) {
    url.searchParams.set("api_key", key);
  }
  return url.toString();
}

/** Save `blob` as a file named `filename` (a download of the browser). */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url;
  link.download = filename;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}
