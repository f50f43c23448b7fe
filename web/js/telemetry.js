// The telemetry websocket (/ws/telemetry): status at least once a second, vehicle
// state at 25 Hz in flight, replans, flight events. Reconnects by itself.
//
// `serverAge()` and `stateAge()` say how old the newest messages are, so that the
// pages can show stale data as stale rather than as a frozen picture.

const RECONNECT_MAX_MS = 5000;

export class Telemetry extends EventTarget {
  constructor(url = "/ws/telemetry") {
    super();
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    this.url = `${scheme}//${location.host}${url}`;
    this.socket = null;
    this.open = false;
    this.lastMessageAt = null;
    this.lastStateAt = null;
    this.lastStatus = null;
    this.lastState = null;
    this.retryMs = 500;
    this.connect();
  }

  connect() {
    let socket;
    try {
      socket = new WebSocket(this.url);
    } catch {
      this.retry();
      return;
    }
    this.socket = socket;
    socket.addEventListener("open", () => {
      this.open = true;
      this.retryMs = 500;
      this.dispatchEvent(new Event("open"));
    });
    socket.addEventListener("message", (e) => {
      let msg;
      try {
        msg = JSON.parse(e.data);
      } catch {
        return;
      }
      const now = performance.now();
      this.lastMessageAt = now;
      if (msg.type === "status") this.lastStatus = msg;
      if (msg.type === "state") {
        this.lastStateAt = now;
        this.lastState = msg;
      }
      this.dispatchEvent(new CustomEvent(msg.type, { detail: msg }));
    });
    socket.addEventListener("close", () => {
      const was = this.open;
      this.open = false;
      this.socket = null;
      if (was) this.dispatchEvent(new Event("close"));
      this.retry();
    });
  }

  retry() {
    setTimeout(() => this.connect(), this.retryMs);
    this.retryMs = Math.min(RECONNECT_MAX_MS, this.retryMs * 2);
  }

  /** Seconds since any message (Infinity before the first). */
  serverAge() {
    return this.lastMessageAt === null ? Infinity : (performance.now() - this.lastMessageAt) / 1000;
  }

  /** Seconds since the last vehicle state (Infinity before the first). */
  stateAge() {
    return this.lastStateAt === null ? Infinity : (performance.now() - this.lastStateAt) / 1000;
  }
}
