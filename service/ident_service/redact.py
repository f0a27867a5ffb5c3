"""What may leave the server in a message: no server paths, no long echoes, no secrets.

Examples
--------
>>> scrub_paths("The file /srv/data/tmp/upload-1.part does not parse; see POST /logs/{id}")
'The file <server path> does not parse; see POST /logs/{id}'
>>> shorten("x" * 500, 100)[-16:], len(shorten("x" * 500, 100)) <= 100
('x... (500 chars)', True)
>>> redact_secrets('GET /stream/identify?api_key=s3cret&x=1')
'GET /stream/identify?api_key=***&x=1'
"""

from __future__ import annotations

import logging
import re

#: Paths of the API itself, which messages may name (``POST /estimates/{id}/rerun``).
API_PATHS = ("/logs", "/robots", "/estimates", "/stream", "/health", "/docs", "/openapi")
_PATH = re.compile(r"(?<![\w.:/~-])(?:[A-Za-z]:)?[/\\][^\s'\"<>|,;()\[\]]+")
_SECRET = re.compile(r"(?i)((?:api[_-]?key|token|secret|password)=)[^&\s\"']*")


def scrub_paths(text: str) -> str:
    """``text`` with every absolute file path (at least two components) replaced."""

    def replace(match: re.Match) -> str:
        path = match.group(0)
        if path.startswith(API_PATHS) or len(re.findall(r"[/\\]", path)) < 2:
            return path
        return "<server path>"

    return _PATH.sub(replace, text)


def shorten(text: str, limit: int) -> str:
    """At most ``limit`` characters: an echoed header or payload is cut."""
    if len(text) <= limit:
        return text
    tail = f"... ({len(text)} chars)"
    return text[: max(limit - len(tail), 0)] + tail


def redact_secrets(text: str) -> str:
    """Secret query parameters (``api_key=...``) replaced by ``***``."""
    return _SECRET.sub(r"\1***", text)


def clean_message(text: str, limit: int) -> str:
    """A message fit for an answer: no paths, no secrets, short."""
    return shorten(redact_secrets(scrub_paths(text)), limit)


class RedactSecrets(logging.Filter):
    """Log filter: secret query parameters never reach the log (uvicorn's access log prints the
    full path, ``?api_key=`` included)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple) and record.args:
            record.args = tuple(redact_secrets(a) if isinstance(a, str) else a for a in record.args)
        if isinstance(record.msg, str):
            record.msg = redact_secrets(record.msg)
        return True


def install_log_redaction(names=("uvicorn.access", "uvicorn.error", "uvicorn")) -> None:
    """Add :class:`RedactSecrets` to the named loggers (once each)."""
    for name in names:
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactSecrets) for f in logger.filters):
            logger.addFilter(RedactSecrets())
