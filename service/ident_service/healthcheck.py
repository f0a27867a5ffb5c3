"""Container health check: ``python -m ident_service.healthcheck``: exit 0 when ``/health`` is 200.

Sends ``X-API-Key`` from ``IDENT_API_KEY`` when set; port from ``IDENT_PORT`` (default 8000).
``ident serve`` does not read ``IDENT_PORT``: the image's command passes it
(``ident serve --port "$IDENT_PORT"``), so the service and its check agree on the port.
"""

from __future__ import annotations

import os
import sys
import urllib.request


def main() -> int:
    port = os.environ.get("IDENT_PORT", "8000")
    request = urllib.request.Request(f"http://127.0.0.1:{port}/health")
    key = os.environ.get("IDENT_API_KEY")
    if key:
        request.add_header("X-API-Key", key)
    try:
        with urllib.request.urlopen(request, timeout=4) as response:
            return 0 if response.status == 200 else 1
    except OSError:
        return 1


if __name__ == "__main__":
    sys.exit(main())
