"""Helper process of the live tests: send one large frame to /stream/identify when told.

Run as ``python -m tests.service.ws_sender URL KIND BYTES ROWS``; prints ``READY`` once configured,
sends the frame on a line from stdin, then prints ``REPLY <json>``. A separate process, so the
test's own threads (which time /health) do not share an interpreter lock with the sender.
"""

from __future__ import annotations

import json
import sys

import numpy as np
from websockets.sync.client import connect


def frame_of(kind: str, size: int, max_rows: int) -> bytes | str:
    """The largest frame of ``kind`` (binary or JSON rows of planar3): ``size`` bytes at most,
    ``max_rows`` rows at most."""
    width = 10
    if kind == "bytes":
        n = min(size // (8 * width), max_rows)
    else:
        n = min(size // (width * 20), max_rows)  # ~20 characters a number in JSON
    t = np.arange(n) * 1e-3
    rows = np.column_stack([t, 0.1 * np.sin(np.outer(t, np.arange(1, width)))])
    if kind == "bytes":
        return rows.astype("<f8").tobytes()
    text = json.dumps({"type": "samples", "rows": rows.tolist()})
    while len(text.encode()) > size:
        n = int(n * 0.97)
        text = json.dumps({"type": "samples", "rows": rows[:n].tolist()})
    return text


def main() -> None:
    url, kind, size, max_rows = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    frame = frame_of(kind, size, max_rows)
    config = {"type": "config", "robot": "planar3", "method": "rls", "report_every": 10**7}
    with connect(url, max_size=2**26, compression=None, open_timeout=60) as ws:
        ws.send(json.dumps(config))
        ws.recv()
        print("READY", len(frame), flush=True)
        sys.stdin.readline()
        ws.send(frame)
        ws.send(json.dumps({"type": "report"}))
        print("REPLY", ws.recv(timeout=120), flush=True)


if __name__ == "__main__":
    main()
