"""Early answers that every client sees: drain the unread request body before responding.

The service answers some requests before it has read their body: 401/403 for an upload
without a valid key (the principal is checked before the body is streamed), 413 from the
``Content-Length`` or as soon as the limit is passed, 415 for another content type. A client
that sends its whole body before reading (Python's urllib and requests, without
``Expect: 100-continue``) is still writing when the answer goes out; when the server then
closes the socket with unread bytes in its receive buffer, the kernel sends a TCP reset and
the client reports ``ConnectionResetError`` instead of the 401 (issue 16 H4; urllib always
sends ``Connection: close``, so uvicorn closes right after the response).

:class:`DrainBodyMiddleware` holds the response back until the rest of the body has been read
and discarded, within two bounds: the whole body at most ``max_bytes`` (a larger declared
``Content-Length`` is not drained at all: the client may then see a reset, as before) and at
most ``timeout_s`` of draining (a slow or stalled client does not hold the answer for ever).
A client that asked for ``100 Continue`` and was never sent it is not sending a body, so
nothing is drained for it.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

log = logging.getLogger(__name__)

Message = dict[str, Any]


class DrainBodyMiddleware:
    """ASGI middleware: read the rest of an unfinished request body before the response.

    Parameters
    ----------
    app : ASGI application
        The wrapped application.
    max_bytes : int
        Largest request body (received plus still expected) that is drained.
    timeout_s : float
        Longest time spent draining one request [s].
    """

    def __init__(self, app: Any, *, max_bytes: int, timeout_s: float) -> None:
        if max_bytes < 0 or timeout_s < 0:
            raise ValueError(f"need max_bytes, timeout_s >= 0; got {max_bytes}, {timeout_s}")
        self.app, self.max_bytes, self.timeout_s = app, max_bytes, timeout_s

    async def __call__(self, scope: Message, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = _BodyState(scope)
        if state.done:  # no body announced: nothing can be left unread
            await self.app(scope, receive, send)
            return

        async def tracked_receive() -> Message:
            message = await receive()
            state.saw(message)
            return message

        async def draining_send(message: Message) -> None:
            if message["type"] == "http.response.start" and not state.done:
                await self._drain(state, receive)
            await send(message)

        await self.app(scope, tracked_receive, draining_send)

    async def _drain(self, state: _BodyState, receive: Any) -> None:
        if state.expect_continue and not state.received_any:
            return  # never told to continue: the client holds its body back
        if state.length is not None and state.length > self.max_bytes:
            log.info("early answer: %d-byte body too large to drain", state.length)
            return
        deadline = time.monotonic() + self.timeout_s
        drained = 0
        while not state.done and state.received <= self.max_bytes:
            left = deadline - time.monotonic()
            if left <= 0:
                log.info("early answer: drained %d bytes in %.1f s", drained, self.timeout_s)
                return
            before = state.received
            try:
                message = await asyncio.wait_for(receive(), left)
            except TimeoutError:
                log.info("early answer: body still arriving after %.1f s", self.timeout_s)
                return
            state.saw(message)
            drained += state.received - before


class _BodyState:
    """What of the request body has been received so far."""

    def __init__(self, scope: Message) -> None:
        headers = {k.lower(): v for k, v in scope.get("headers", [])}
        raw_length = headers.get(b"content-length")
        try:
            self.length: int | None = int(raw_length) if raw_length is not None else None
        except ValueError:
            self.length = None
        chunked = b"transfer-encoding" in headers
        self.expect_continue = headers.get(b"expect", b"").lower() == b"100-continue"
        #: the body's end (or the client's disconnect) has been seen, or there is no body
        self.done = not chunked and not self.length
        self.received = 0
        self.received_any = False

    def saw(self, message: Message) -> None:
        if message["type"] == "http.request":
            self.received_any = True
            self.received += len(message.get("body", b""))
            if not message.get("more_body", False):
                self.done = True
        elif message["type"] == "http.disconnect":
            self.done = True
