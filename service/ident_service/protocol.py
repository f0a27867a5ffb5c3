"""uvicorn's HTTP/1.1 protocol (h11) with read deadlines for slow clients.

uvicorn times out an idle keep-alive connection, but not a client that sends a request slowly:
a connection opened and left silent, or a head sent a byte at a time, or a body that stops
half-way, holds its socket and its buffers for good. :func:`timed_protocol` makes a protocol
class that gives

- a request's head (request line and headers) ``header_timeout_s`` from the connection's start
  or the head's first byte: past it the client gets ``408 Request Timeout`` and the connection
  is closed (closed without an answer when nothing of a request came, as uvicorn closes an
  idle keep-alive connection);
- a request's body ``body_timeout_s`` between two reads: past it (a client that stops sending)
  the route sees the client gone, the client gets a 408 if no response had begun, and the
  connection is closed. Time the route takes to read is not counted (reading paused by flow
  control restarts the clock).

Websocket connections are handed to the websocket protocol after their head and are not
timed here (they have their ping timeout).
"""

from __future__ import annotations

import asyncio
import logging

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("ident_service.protocol")


def _timeout_response(message: str) -> bytes:
    body = message.encode("ascii")
    return (
        b"HTTP/1.1 408 Request Timeout\r\n"
        b"content-type: text/plain; charset=utf-8\r\n"
        b"connection: close\r\n"
        b"content-length: " + str(len(body)).encode("ascii") + b"\r\n\r\n" + body
    )


class TimedH11Protocol(H11Protocol):
    """:class:`H11Protocol` with the head and body deadlines of the class attributes."""

    header_timeout_s: float = 10.0
    body_timeout_s: float = 30.0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._deadline: asyncio.TimerHandle | None = None
        self._timing: str | None = None  # "head" or "body": what the deadline is for

    # -- the protocol's events ----------------------------------------------------------------
    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm("head", self.header_timeout_s)

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        self._follow()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)

    # -- the deadlines ------------------------------------------------------------------------
    def _handed_over(self) -> bool:
        """Closed, or given to another protocol (a websocket upgrade)."""
        return self.transport.is_closing() or self.transport.get_protocol() is not self

    def _follow(self) -> None:
        """Set the deadline for what the connection now waits for from the client."""
        if self._handed_over():
            self._disarm()
            return
        state = self.conn.their_state
        if state is h11.IDLE:  # part of a head: its clock runs from its first byte
            if self._timing != "head":
                self._arm("head", self.header_timeout_s)
        elif state is h11.SEND_BODY:  # a body: its clock restarts at every read
            self._arm("body", self.body_timeout_s)
        else:  # the request is in (the route runs) or the connection is done
            self._disarm()

    def _arm(self, what: str, seconds: float) -> None:
        self._disarm()
        self._timing = what
        self._deadline = self.loop.call_later(seconds, self._expired)

    def _disarm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
        self._deadline, self._timing = None, None

    def _expired(self) -> None:
        what = self._timing
        self._deadline, self._timing = None, None
        if self._handed_over():
            return
        state = self.conn.their_state
        if what == "body" and state is h11.SEND_BODY and self.flow.read_paused:
            self._arm("body", self.body_timeout_s)  # the route is not reading: not the client's
            return
        if (what, state) not in (("head", h11.IDLE), ("body", h11.SEND_BODY)):
            return  # the client caught up in the meantime
        idle = self.cycle is None or self.cycle.response_complete
        if what == "head" and not idle:
            return  # a response is being sent: the head of the next request waits for it
        if what == "head" and not self.conn.trailing_data[0]:
            self.transport.close()  # nothing of a request: closed as an idle keep-alive one
            return
        client = f"{self.client[0]}:{self.client[1]}" if self.client else "a client"
        seconds = self.header_timeout_s if what == "head" else self.body_timeout_s
        if what == "head":
            message = f"the request's headers were not received within {seconds:g} s"
        else:
            message = f"the request's body stopped for more than {seconds:g} s"
        log.warning("closing %s: %s", client, message)
        if idle or not self.cycle.response_started:
            self.transport.write(_timeout_response(message))
        if not idle:  # the route waiting for the body sees the client gone
            self.cycle.disconnected = True
            self.cycle.message_event.set()
        self.transport.close()


def timed_protocol(header_timeout_s: float, body_timeout_s: float) -> type[TimedH11Protocol]:
    """A :class:`TimedH11Protocol` class with these deadlines, s, for ``uvicorn.Config(http=)``."""
    return type(
        "TimedH11Protocol",
        (TimedH11Protocol,),
        {"header_timeout_s": float(header_timeout_s), "body_timeout_s": float(body_timeout_s)},
    )
