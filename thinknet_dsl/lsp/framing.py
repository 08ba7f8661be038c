"""The language server's input: LSP messages read with bounds, every bad one answered.

pygls 2.1 reads a `Content-Length` header and then that many bytes at once, however many it
says (`Content-Length: 1000000000000` is a MemoryError that ends the server), and drops a
message whose params do not fit the method's types without an answer. `serve` reads instead:

- a header block of at most `MAX_HEADER_BYTES`, and a body of at most `max_message_bytes()`;
- the body parsed by `fileio.load_json` (nesting, integer digits bounded; lone surrogates mended).

Every message it cannot handle is answered with a JSON-RPC error and the server reads on:
-32700 for a body that is not JSON, -32600 for a header block or a message that is not
JSON-RPC, -32602 for a request whose params do not fit its method (each with the request's id,
or null when there is none to give). A notification is never answered, only logged. A body over
the limit is answered at once, then read and thrown away in chunks, so the next message is
read from where it starts. A header block without a usable `Content-Length` is answered and
the stream read on from the next block. The server stops at the end of its input (a body cut
short included).
"""

from __future__ import annotations

import asyncio
import logging
import os
import re
import threading
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any, BinaryIO, TypeVar

from cattrs import transform_error
from cattrs.errors import ClassValidationError
from lsprotocol.types import EXIT, ResponseErrorMessage
from pygls.protocol import JsonRPCNotification, JsonRPCRequestMessage, JsonRPCResponseMessage, LanguageServerProtocol

from thinknet_dsl.base.fileio import load_json, max_file_bytes

logger = logging.getLogger(__name__)
T = TypeVar("T")

#: The most bytes of headers before a body (LSP sends one or two short lines).
MAX_HEADER_BYTES = 4096
_CHUNK = 1 << 20
_LENGTH = re.compile(rb"[0-9]{1,20}")
_CAMEL = re.compile(r"_([a-z])")
_HEADER = re.compile(rb"content-length[ \t]*:", re.IGNORECASE)

PARSE_ERROR, INVALID_REQUEST, INVALID_PARAMS = -32700, -32600, -32602


def max_message_bytes() -> int:
    """The largest message body read: `TNETC_LSP_MAX_MESSAGE_BYTES`, else twice the file limit
    (`TNETC_MAX_FILE_BYTES`), since a message carries a whole document, escaped."""
    value = os.environ.get("TNETC_LSP_MAX_MESSAGE_BYTES", "")
    return int(value) if value.isdigit() and int(value) > 0 else 2 * max_file_bytes()


class Refused(Exception):
    """A message the server cannot handle: the JSON-RPC error to answer it with.

    `msg_id` is the request's id (None: answered with id null); `notification` messages are
    not answered; `skip` bytes of body are still to be read past."""

    def __init__(
        self, code: int, message: str, msg_id: int | str | None = None, notification: bool = False, skip: int = 0
    ) -> None:
        super().__init__(message)
        self.code, self.message, self.msg_id, self.notification, self.skip = code, message, msg_id, notification, skip


class TnetProtocol(LanguageServerProtocol):
    """pygls' protocol, refusing a message whose fields do not fit its method with `Refused`
    (pygls logs a traceback and drops it), and answering `Refused` messages."""

    def structure_message(self, data: dict[str, Any]) -> Any:
        if "jsonrpc" not in data:  # a plain object inside a message
            return data
        method, request = data.get("method"), "id" in data
        if request and "error" in data:
            kind: Any = ResponseErrorMessage
        elif "method" in data:
            kind = self.get_message_type(method)
            if kind is None:  # a method pygls has no type for: pygls answers that it is not found
                kind = JsonRPCRequestMessage if request else JsonRPCNotification
                data = {"params": None, **data}
        else:
            kind = self._result_types.pop(data["id"], None) or JsonRPCResponseMessage
        try:
            return self._converter.structure(data, kind)
        except Exception as error:
            details = transform_error(error) if isinstance(error, ClassValidationError) else [str(error)]
            details = [_CAMEL.sub(lambda m: m[1].upper(), d) for d in details]  # the names the client sent
            what = f"`{method}`" if "method" in data else "a response"
            text = f"the params of {what} do not fit its types: {'; '.join(details[:5])}"
            code = INVALID_PARAMS if "method" in data else INVALID_REQUEST
            raise Refused(code, text, data["id"] if request else None, notification=not request) from None

    def handle_message(self, message: Any) -> None:
        """pygls' handling, except that a request after `shutdown` is answered with an error (pygls drops it)."""
        if self._shutdown and getattr(message, "method", EXIT) != EXIT and getattr(message, "id", None) is not None:
            self.refuse(Refused(INVALID_REQUEST, "the server is shutting down: it handles only `exit` now", message.id))
            return
        super().handle_message(message)

    def refuse(self, refused: Refused) -> None:
        """Log `refused` and, unless it is about a notification, answer it."""
        logger.warning("refused a message: %s", refused.message)
        if not refused.notification:
            error = {"code": refused.code, "message": refused.message}
            self._send_data({"jsonrpc": "2.0", "id": refused.msg_id, "error": error})


def message(protocol: TnetProtocol, body: bytes) -> Any:
    """The structured message in `body`; raises `Refused` for anything that is not one."""
    try:
        data = load_json(body, max_bytes=len(body))
    except ValueError as error:  # not JSON, not UTF-8, or past a bound
        raise Refused(PARSE_ERROR, f"the message is not JSON: {error}") from None
    if not isinstance(data, dict):
        raise Refused(INVALID_REQUEST, "a message is one JSON object (LSP has no batches)")
    msg_id = data.get("id")
    good_id = isinstance(msg_id, int | str) and not isinstance(msg_id, bool)
    notification = "id" not in data and isinstance(data.get("method"), str)
    answer_to = msg_id if good_id else None
    if "id" in data and not good_id:
        raise Refused(INVALID_REQUEST, "the `id` of a message is a number or a string")
    if data.get("jsonrpc") != "2.0":
        raise Refused(INVALID_REQUEST, 'a message has `"jsonrpc": "2.0"`', answer_to, notification)
    if "method" in data and not isinstance(data["method"], str):
        raise Refused(INVALID_REQUEST, "the `method` of a message is a string", answer_to)
    if "method" not in data and "id" not in data:
        raise Refused(INVALID_REQUEST, "a message has a `method` (a request or notification) or an `id` (a response)")
    return protocol.structure_message(data)


class Input:
    """The client's byte stream, read in `executor` (reads block) while the event loop runs on."""

    def __init__(self, stream: BinaryIO, executor: Executor) -> None:
        self.stream, self.executor = stream, executor
        self.pushed = b""
        """What was read past a message's start, to be read again."""

    async def _call(self, read: Callable[[int], T], size: int) -> T:
        return await asyncio.get_running_loop().run_in_executor(self.executor, read, size)

    async def _line(self) -> tuple[bytes, bool]:
        """The next line with its end (b"" at the end of the input), and whether it is whole: of
        a line longer than `MAX_HEADER_BYTES`, only the last that many bytes are kept."""
        if self.pushed:
            line, self.pushed = self.pushed, b""
            return line, True
        line = await self._call(self.stream.readline, MAX_HEADER_BYTES)
        whole = line.endswith(b"\n") or len(line) < MAX_HEADER_BYTES
        while not line.endswith(b"\n") and (chunk := await self._call(self.stream.readline, _CHUNK)):
            line = (line + chunk)[-MAX_HEADER_BYTES:]
        return line, whole

    async def body(self, limit: int) -> bytes | None:
        """The next message's body, or None at the end of the input; raises `Refused` for bytes
        that are no header, a header block without a usable `Content-Length`, or a body over
        `limit` bytes. Bytes before a `Content-Length` (what a length that lied leaves behind) are
        refused on their own, and the header after them read next."""
        length, problem, lines = None, None, 0
        while True:
            line, whole = await self._line()
            if not line:
                return None
            found = _HEADER.search(line)
            if not whole or (found is not None and found.start() > 0):
                self.pushed = line[found.start() :] if found else b""
                raise Refused(INVALID_REQUEST, "bytes that are no message (after a `Content-Length` that lied?)")
            line = line.rstrip(b"\r\n")
            if not line and not lines:  # a stray line end between messages
                continue
            if not line:
                break
            lines += 1
            name, colon, value = line.partition(b":")
            if not colon:
                problem = f"a header line is not `Name: value`: {line[:60]!r}"
            elif name.strip().lower() == b"content-length":
                if _LENGTH.fullmatch(value.strip()) is None:
                    problem = f"`Content-Length` is not a number of bytes: {value.strip()[:30]!r}"
                elif length is not None and length != int(value):
                    problem = "two different `Content-Length` headers"
                else:
                    length = int(value)
        if problem is not None or length is None:
            raise Refused(INVALID_REQUEST, problem or "a message without a `Content-Length` header")
        if length > limit:
            text = (
                f"a message of {length:,} bytes is over the limit of {limit:,} "
                "(set TNETC_LSP_MAX_MESSAGE_BYTES to raise it); it is read past and dropped"
            )
            raise Refused(INVALID_REQUEST, text, skip=length)
        body = await self._call(self.stream.read, length)
        if len(body) < length:
            logger.warning("the input ended inside a message (%d of %d bytes)", len(body), length)
            return None
        return body

    async def skip(self, count: int) -> bool:
        """Read and drop `count` bytes, a chunk at a time; False if the input ends first."""
        while count > 0:
            chunk = await self._call(self.stream.read, min(count, _CHUNK))
            if not chunk:
                return False
            count -= len(chunk)
        return True


async def serve(protocol: TnetProtocol, input: Input, stop: threading.Event) -> None:
    """Read and handle messages until the input ends or `stop` is set."""
    limit = max_message_bytes()
    while not stop.is_set():
        try:
            body = await input.body(limit)
            if body is None:
                break
            found = message(protocol, body)
        except Refused as refused:
            protocol.refuse(refused)
            if refused.skip and not await input.skip(refused.skip):
                break
            continue
        try:
            protocol.handle_message(found)
        except Exception:  # pygls answers a failing request itself; this is anything else
            logger.exception("could not handle a message")
