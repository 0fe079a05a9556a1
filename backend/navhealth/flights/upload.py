"""Receive an upload body as a stream: multipart ``file`` part or a raw ZIP body.

The file is written to the store's ``tmp/`` while it is hashed; the size limit is enforced
on the bytes as they arrive (the request's ``Content-Length`` is checked first when given),
so an oversized upload is cut off early and leaves no file behind. The file's own name (the
multipart part's ``filename``, else ``X-File-Name`` or ``Content-Disposition`` of a raw body)
comes back with it, for the upload history.
"""

from __future__ import annotations

import re
from collections.abc import AsyncIterator
from typing import Any, NamedTuple
from urllib.parse import unquote

from python_multipart.multipart import MultipartParser, parse_options_header

from navhealth.errors import InvalidInput, PayloadTooLarge, UnsupportedMediaType
from navhealth.storage import RawStore, TempUpload, TooLarge

RAW_TYPES = {"application/zip", "application/octet-stream", "application/x-zip-compressed"}
MULTIPART = "multipart/form-data"
#: allowance for the multipart envelope and small form fields beyond the file's limit
ENVELOPE = 1 << 20
MAX_FIELD = 64 << 10
TEXT_FIELDS = {"tail", "flight_id", "start_utc", "model", "csrf_token"}
#: longest file name kept (the column's width)
MAX_FILE_NAME = 255
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


class ReceivedUpload(NamedTuple):
    file: TempUpload  #: the body's file, hashed, in the store's ``tmp/``
    fields: dict[str, str]  #: the text form fields (:data:`TEXT_FIELDS`)
    file_name: str | None  #: the file's own name as the client gave it, cleaned; None if none


def clean_file_name(raw: bytes | str | None) -> str | None:
    """A client's file name as shown to users: its last path part, no control characters.

    Some clients send the whole path (``C:\\logs\\f.zip``); only the name is kept.
    """
    if raw is None:
        return None
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
    name = _CONTROL.sub("", re.split(r"[/\\]", text)[-1]).strip()
    return name[:MAX_FILE_NAME] or None


def _header_file_name(headers: Any) -> str | None:
    """``X-File-Name`` (percent-encoded, as the upload page sends it) or the raw body's
    ``Content-Disposition`` filename."""
    given = headers.get("x-file-name")
    if given:
        return clean_file_name(unquote(given))
    disposition = headers.get("content-disposition")
    if disposition:
        _, opts = parse_options_header(disposition)
        return clean_file_name(opts.get(b"filename"))
    return None


class _Form:
    def __init__(self, store: RawStore, limit: int) -> None:
        self.store, self.limit = store, limit
        self.fields: dict[str, str] = {}
        self.file: TempUpload | None = None
        self.file_name: str | None = None
        self.error: Exception | None = None
        self._writer: Any = None
        self._hname = b""
        self._hvalue = b""
        self._headers: dict[bytes, bytes] = {}
        self._name: str | None = None
        self._buf = bytearray()

    def callbacks(self) -> dict[str, Any]:
        return {
            "on_part_begin": self._part_begin,
            "on_header_field": lambda d, a, b: self._add("_hname", d[a:b]),
            "on_header_value": lambda d, a, b: self._add("_hvalue", d[a:b]),
            "on_header_end": self._header_end,
            "on_headers_finished": self._headers_finished,
            "on_part_data": self._data,
            "on_part_end": self._part_end,
        }

    def _add(self, attr: str, data: bytes) -> None:
        setattr(self, attr, getattr(self, attr) + data)

    def _part_begin(self) -> None:
        self._headers, self._name, self._buf = {}, None, bytearray()

    def _header_end(self) -> None:
        self._headers[self._hname.lower()] = self._hvalue
        self._hname, self._hvalue = b"", b""

    def _headers_finished(self) -> None:
        _, opts = parse_options_header(self._headers.get(b"content-disposition", b""))
        name = opts.get(b"name", b"").decode("utf-8", "replace")
        self._name = name
        if name == "file":
            if self._writer is not None or self.file is not None:
                self.error = InvalidInput("send exactly one 'file' part")
                return
            self._writer = self.store.writer()
            self.file_name = clean_file_name(opts.get(b"filename"))

    def _data(self, data: bytes, start: int, end: int) -> None:
        if self.error is not None:
            return
        chunk = data[start:end]
        if self._name == "file" and self._writer is not None:
            if self._writer.size + len(chunk) > self.limit:
                self.error = PayloadTooLarge(f"upload exceeds {self.limit // (1 << 20)} MiB")
                return
            self._writer.write(chunk)
        else:
            self._buf += chunk
            if len(self._buf) > MAX_FIELD:
                self.error = InvalidInput(f"form field {self._name!r} is too long")

    def _part_end(self) -> None:
        if self.error is not None:
            return
        if self._name == "file" and self._writer is not None:
            self.file = self._writer.finish()
            self._writer = None
        elif self._name in TEXT_FIELDS:
            self.fields[self._name] = self._buf.decode("utf-8", "replace").strip()

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.abort()
            self._writer = None
        if self.file is not None:
            self.file.discard()
            self.file = None


async def receive_upload(
    headers: Any, stream: AsyncIterator[bytes], store: RawStore, limit: int
) -> ReceivedUpload:
    """Stream the request body into a temp file; returns it, the text form fields and the
    file's own name.

    Raises 413 past ``limit``, 415 for another content type, 422 without a ``file`` part.
    Nothing is left in ``tmp/`` when it raises.
    """
    ctype, opts = parse_options_header(headers.get("content-type"))
    ctype_s = ctype.decode("latin-1").lower()
    length = headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > limit + ENVELOPE:
        raise PayloadTooLarge(f"upload exceeds {limit // (1 << 20)} MiB")
    if ctype_s in RAW_TYPES:
        try:
            file = await store.receive(stream, limit=limit)
            return ReceivedUpload(file, {}, _header_file_name(headers))
        except TooLarge:
            raise PayloadTooLarge(f"upload exceeds {limit // (1 << 20)} MiB") from None
    if ctype_s != MULTIPART:
        raise UnsupportedMediaType(
            f"Content-Type must be {MULTIPART} (a 'file' part) or application/zip; "
            f"got {ctype_s or 'none'!r}"
        )
    boundary = opts.get(b"boundary")
    if not boundary:
        raise InvalidInput("multipart body without a boundary")
    form = _Form(store, limit)
    parser = MultipartParser(boundary, form.callbacks())
    total = 0
    try:
        async for chunk in stream:
            total += len(chunk)
            if total > limit + ENVELOPE:
                raise PayloadTooLarge(f"upload exceeds {limit // (1 << 20)} MiB")
            parser.write(chunk)
            if form.error is not None:
                raise form.error
        parser.finalize()
        if form.error is not None:
            raise form.error
        if form.file is None:
            raise InvalidInput("multipart upload without a 'file' part")
    except BaseException as exc:
        form.abort()
        if isinstance(exc, ValueError) and not isinstance(exc, InvalidInput | PayloadTooLarge):
            raise InvalidInput(f"malformed multipart body: {exc}") from None
        raise
    return ReceivedUpload(form.file, form.fields, form.file_name or _header_file_name(headers))
