"""Issue 16 H4: an answer given before the body was read reaches a client still sending it.

A real uvicorn server (both of its HTTP implementations) on a free loopback port; the client
is Python's urllib, which sends the whole body (no ``Expect: 100-continue``, and
``Connection: close``) before it reads. Before the fix every case here ended in
``ConnectionResetError``/``BrokenPipeError`` on the client.
"""

from __future__ import annotations

import socket
import time
import urllib.error
import urllib.request

import pytest

from navhealth.main import create_app

from .helpers import make_org, new_database, service_settings
from .live import NullRunner, serve

BOUNDARY = "nh-early-answer"
MB = 1 << 20


@pytest.fixture(scope="module", params=["httptools", "h11"])
def server(request, tmp_path_factory):
    """(base URL, API key) of a live server: upload limit 4 MiB, drain bound 16 MiB / 2 s."""
    tmp = tmp_path_factory.mktemp(f"early-{request.param}")
    url, drop = new_database("sqlite", tmp)
    settings = service_settings(
        url, tmp / "data", max_upload_mb=4.0, drain_max_mb=16.0, drain_timeout_s=2.0
    )
    _, key = make_org(url)
    with serve(create_app(settings, runner=NullRunner()), http=request.param) as base:
        yield base, key
    drop()


def _multipart(n_bytes: int) -> bytes:
    head = (
        f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="file"; filename="f.zip"\r\n'
        "Content-Type: application/zip\r\n\r\n"
    ).encode()
    return head + b"\x00" * n_bytes + f"\r\n--{BOUNDARY}--\r\n".encode()


def _post(base: str, body: bytes, headers: dict[str, str]) -> tuple[int, bytes]:
    """Status and body of a urllib POST to the upload route (raises on a reset)."""
    req = urllib.request.Request(f"{base}/api/v1/flights", data=body, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


MULTIPART = {"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}


def test_unauthenticated_6mb_upload_reads_401(server):
    base, _ = server
    status, body = _post(base, _multipart(6 * MB), MULTIPART)
    assert status == 401
    assert b'"unauthorized"' in body


def test_wrong_key_6mb_upload_reads_401(server):
    base, _ = server
    status, _ = _post(base, _multipart(6 * MB), {**MULTIPART, "Authorization": "Bearer nope"})
    assert status == 401


def test_too_large_upload_reads_413(server):
    """Refused from its Content-Length (6 MiB > 4 MiB) before a byte of it was read."""
    base, key = server
    status, body = _post(base, _multipart(6 * MB), {**MULTIPART, "Authorization": f"Bearer {key}"})
    assert status == 413
    assert b'"payload_too_large"' in body


def test_wrong_content_type_reads_415(server):
    """Within the 4 MiB upload limit (a larger one is 413 first), refused unread."""
    base, key = server
    headers = {"Content-Type": "text/plain", "Authorization": f"Bearer {key}"}
    status, _ = _post(base, b"x" * (4 * MB - 4096), headers)
    assert status == 415


def test_connection_stays_usable_after_a_drained_answer(server):
    """Keep-alive client: the drained 401 is followed by a good request on the same socket."""
    base, _ = server
    host, port = base.removeprefix("http://").split(":")
    body = _multipart(3 * MB)
    with socket.create_connection((host, int(port)), timeout=10) as s:
        s.sendall(
            b"POST /api/v1/flights HTTP/1.1\r\nHost: x\r\n"
            + f"Content-Type: {MULTIPART['Content-Type']}\r\n".encode()
            + f"Content-Length: {len(body)}\r\n\r\n".encode()
            + body
            + b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
        )
        data = _read_all(s)
    assert data.startswith(b"HTTP/1.1 401")
    assert b"HTTP/1.1 200" in data  # the /healthz answer after it


def test_body_over_the_drain_bound_is_not_drained(server):
    """The control: 20 MiB declared > the 16 MiB bound -> answered at once, and urllib sees
    the reset this fix removes within the bound (so the tests above do detect it)."""
    base, _ = server
    with pytest.raises(OSError) as exc:
        _post(base, _multipart(20 * MB), MULTIPART)
    assert isinstance(exc.value, ConnectionError) or isinstance(
        getattr(exc.value, "reason", None), ConnectionError
    ), exc.value


def test_stalled_body_is_answered_after_the_drain_timeout(server):
    """A client that announces 6 MiB, sends 1 MiB and stops gets its 401 after ~2 s."""
    base, _ = server
    host, port = base.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=15) as s:
        s.sendall(
            b"POST /api/v1/flights HTTP/1.1\r\nHost: x\r\nContent-Type: application/zip\r\n"
            + f"Content-Length: {6 * MB}\r\n\r\n".encode()
            + b"\x00" * MB
        )
        t0 = time.monotonic()
        first = s.recv(64)
        waited = time.monotonic() - t0
    assert first.startswith(b"HTTP/1.1 401")
    assert 1.5 <= waited < 10, waited


def test_expect_100_continue_client_is_answered_without_sending_its_body(server):
    """Nothing is drained for a client still waiting for ``100 Continue``."""
    base, _ = server
    host, port = base.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=5) as s:
        s.sendall(
            b"POST /api/v1/flights HTTP/1.1\r\nHost: x\r\nContent-Type: application/zip\r\n"
            + f"Content-Length: {6 * MB}\r\nExpect: 100-continue\r\n\r\n".encode()
        )
        t0 = time.monotonic()
        first = s.recv(64)
        assert time.monotonic() - t0 < 1.5
    assert first.startswith(b"HTTP/1.1 401")


def _read_all(s: socket.socket) -> bytes:
    chunks = []
    while chunk := s.recv(65536):
        chunks.append(chunk)
    return b"".join(chunks)
