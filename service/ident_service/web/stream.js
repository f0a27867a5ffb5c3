// Streaming a stored log to WS /stream/identify, as the protocol says (service/README.md):
// the configuration, `ready` with the columns, binary frames of little-endian float64 rows,
// `estimate` messages every report_every samples, `end` for the final estimate.
//
// The rows come from GET /logs/{id}/rows in the stream's column order, as bytes: they are
// forwarded unchanged (no conversion, so the server sees the very numbers of the log). The
// client counts the samples as the server does and waits for each estimate that is due before
// it sends the next frame, so the socket never queues more than one frame.

import { logRows, websocketURL } from "./api.js";

/** A websocket whose messages are awaited one by one. */
class Socket {
  constructor(url) {
    this.ws = new WebSocket(url);
    this.ws.binaryType = "arraybuffer";
    this.queue = [];
    this.waiting = null;
    this.closed = null;
    this.opened = new Promise((resolve, reject) => {
      this.ws.onopen = resolve;
      this.ws.onerror = () => reject(new Error("the websocket could not connect"));
    });
    this.ws.onmessage = (event) => this.deliver({ message: JSON.parse(event.data) });
    this.ws.onclose = (event) => {
      this.closed = event;
      this.deliver({ close: event });
    };
  }

  deliver(item) {
    if (this.waiting) {
      const resolve = this.waiting;
      this.waiting = null;
      resolve(item);
    } else {
      this.queue.push(item);
    }
  }

  /** The next message; an Error when the socket closes first or the server says `error`. */
  async next() {
    const item = this.queue.length
      ? this.queue.shift()
      : await new Promise((resolve) => (this.waiting = resolve));
    if (item.close) {
      this.queue.push(item); // every later call sees the close too
      const reason = item.close.reason ? `: ${item.close.reason}` : "";
      throw new Error(`the stream closed (code ${item.close.code})${reason}`);
    }
    if (item.message.type === "error") {
      throw new Error(`the stream refused it (${item.message.code}): ${item.message.detail}`);
    }
    return item.message;
  }

  send(data) {
    this.ws.send(data);
  }

  close() {
    if (this.ws.readyState <= WebSocket.OPEN) {
      this.ws.close(1000);
    }
  }
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

/**
 * Stream the stored log `logId` for `robot`; calls `onReady(ready, rows)`, then
 * `onEstimate(message, final)` for each estimate; resolves with the final estimate.
 *
 * `batchRows` rows per binary frame, `paceMs` pause after each frame, `stop()` of the returned
 * handle ends the stream early (the final estimate of the samples sent so far).
 */
export function streamLog({ logId, robot, model, method, reportEvery, batchRows, paceMs,
                            onReady, onEstimate, onProgress }) {
  let stopping = false;
  let socket = null;
  const done = (async () => {
    const rows = await logRows(logId, robot, model);
    socket = new Socket(websocketURL("/stream/identify"));
    await socket.opened;
    try {
      const config = { type: "config", robot, model, method, report_every: reportEvery };
      if (rows.dt !== null) {
        config.dt = rows.dt; // the log's median step: the batch pipeline's
      }
      socket.send(JSON.stringify(config));
      const ready = await socket.next();
      if (ready.type !== "ready") {
        throw new Error(`expected the ready message, got ${ready.type}`);
      }
      if (ready.columns.join(",") !== rows.columns.join(",")) {
        throw new Error(`the log's columns ${rows.columns} are not the stream's ${ready.columns}`);
      }
      onReady(ready, rows);
      const rowBytes = 8 * rows.width;
      let since = 0;
      for (let start = 0; start < rows.rows && !stopping; start += batchRows) {
        const stop = Math.min(start + batchRows, rows.rows);
        socket.send(rows.bytes.subarray(start * rowBytes, stop * rowBytes));
        since += stop - start;
        if (since >= reportEvery) { // the server answers this frame with an estimate
          since = 0;
          onEstimate(await socket.next(), false);
        }
        onProgress(stop, rows.rows);
        if (paceMs > 0) {
          await sleep(paceMs);
        }
      }
      socket.send(JSON.stringify({ type: "end" }));
      const final = await socket.next();
      onEstimate(final, true);
      return final;
    } finally {
      socket.close();
    }
  })();
  return {
    done,
    stop() {
      stopping = true;
    },
  };
}
