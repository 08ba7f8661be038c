"""`tnetc lsp` fed hostile bytes over stdio: every bad message gets a JSON-RPC error and the
server answers the next good one, in bounded memory (each server runs under RLIMIT_AS)."""

from __future__ import annotations

import json
import os
import queue
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import need_extra

need_extra("lsp")

MEMORY = 1_500_000_000  # bytes of address space each server may take
TEXT = "type part\naction Pick(p: part) { }\n"
PICK = {"line": 1, "character": 8}  # on `Pick`


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


class Server:
    """`tnetc lsp` in a subprocess, spoken to in raw bytes; what it sends is read in a thread."""

    def __init__(self, folder: Path, **env: str) -> None:
        self.uri = (folder / "main.tnet").as_uri()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "thinknet_dsl.cli", "lsp"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            preexec_fn=_limit_memory,
            env={**os.environ, **env},
        )
        self.messages: queue.Queue[dict[str, Any] | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.send({"jsonrpc": "2.0", "id": 0, "method": "initialize", "params": {"capabilities": {}}})
        assert "result" in self.reply(0)
        self.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
        item = {"uri": self.uri, "languageId": "tnet", "version": 1, "text": TEXT}
        self.send({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": item}})

    def _read(self) -> None:
        out = self.process.stdout
        assert out is not None
        while True:
            length = None
            while (line := out.readline()) not in (b"\r\n", b""):
                if line.lower().startswith(b"content-length:"):
                    length = int(line.split(b":")[1])
            if not line or length is None:
                self.messages.put(None)
                return
            self.messages.put(json.loads(out.read(length)))

    def raw(self, data: bytes) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(data)
        self.process.stdin.flush()

    def send(self, message: dict[str, Any]) -> None:
        self.raw(framed(json.dumps(message).encode()))

    def next(self, timeout: float) -> dict[str, Any]:
        """The next message other than a notification from the server."""
        end = time.monotonic() + timeout
        while True:
            try:
                message = self.messages.get(timeout=max(0.0, end - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"nothing from the server in {timeout} s") from None
            assert message is not None, "the server stopped"
            if "method" not in message:
                return message

    def reply(self, msg_id: int | str | None, timeout: float = 15) -> dict[str, Any]:
        message = self.next(timeout)
        assert message.get("id") == msg_id, message
        return message

    def error(self, msg_id: int | str | None = None, timeout: float = 15) -> dict[str, Any]:
        """The error the server answered with, for request `msg_id` (None: an unidentified message)."""
        message = self.reply(msg_id, timeout)
        assert "error" in message and "id" in message, message
        return message["error"]

    def hover(self, msg_id: int, **extra: Any) -> bytes:
        where = {"textDocument": {"uri": self.uri}, "position": PICK}
        message = {"jsonrpc": "2.0", "id": msg_id, "method": "textDocument/hover", "params": where, **extra}
        return json.dumps(message).encode()

    def serves(self, msg_id: int = 1000) -> None:
        """The server still answers a good request."""
        self.raw(framed(self.hover(msg_id)))
        assert "action Pick(p: part)" in self.reply(msg_id)["result"]["contents"]["value"]

    def peak_rss(self) -> int:
        """The most memory the server has held (bytes, Linux `VmHWM`)."""
        status = Path(f"/proc/{self.process.pid}/status").read_text()
        return int(next(line for line in status.splitlines() if line.startswith("VmHWM:")).split()[1]) * 1024

    def close(self, timeout: float = 15) -> int:
        """Close the server's input and return its exit code."""
        assert self.process.stdin is not None
        self.process.stdin.close()
        code = self.process.wait(timeout)
        assert self.process.stderr is not None and self.process.stdout is not None
        self.process.stderr.close()
        self.process.stdout.close()
        return code


def framed(body: bytes) -> bytes:
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("kb")
    (folder / "main.tnet").write_text(TEXT, encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def server(folder: Path):
    server = Server(folder)
    yield server
    assert server.close() == 0


def test_a_content_length_of_a_terabyte_is_answered_and_read_past_in_bounded_memory(folder: Path) -> None:
    server = Server(folder)
    started = time.monotonic()
    server.raw(b"Content-Length: 1000000000000\r\n\r\n" + b'{"jsonrpc": "2.0", "id": 1, "method": ' + b" " * 20_000_000)
    error = server.error(None)
    assert error["code"] == -32600
    assert "1,000,000,000,000 bytes is over the limit" in error["message"]
    assert "TNETC_LSP_MAX_MESSAGE_BYTES" in error["message"]
    assert server.peak_rss() < 300_000_000  # 20 MB of the body read and dropped, never the terabyte
    assert server.close() == 0  # the input ends inside the body: a clean stop
    assert time.monotonic() - started < 30


def test_a_message_over_the_limit_is_dropped_and_the_next_one_answered(folder: Path) -> None:
    server = Server(folder, TNETC_LSP_MAX_MESSAGE_BYTES="4096")
    server.raw(framed(server.hover(1, padding="x" * 10_000)))
    error = server.error(None)
    assert error["code"] == -32600 and "over the limit of 4,096" in error["message"]
    server.serves()
    assert server.close() == 0


def test_a_content_length_that_lies(server: Server) -> None:
    body = server.hover(1)
    server.raw(b"Content-Length: %d\r\n\r\n" % (len(body) - 5) + body)  # five bytes short
    assert server.error(None)["code"] == -32700
    server.raw(framed(server.hover(2)))
    assert "no message" in server.error(None)["message"]  # the five bytes left over, refused on their own
    assert "result" in server.reply(2)  # and the header after them read
    server.raw(b"Content-Length: %d\r\n\r\n" % (len(body) + 5) + body)  # five bytes long: eats the next header's
    server.raw(framed(server.hover(3)))
    assert server.error(None)["code"] == -32700
    assert "without a `Content-Length`" in server.error(None)["message"]  # what is left of the next header
    server.raw(framed(server.hover(4)))
    assert "no message" in server.error(None)["message"]  # the body that header had
    assert "result" in server.reply(4)


@pytest.mark.parametrize(
    ("data", "says"),
    [
        (b"garbage\r\n\r\n", "a header line is not `Name: value`"),
        (b"Content-Length: x\r\n\r\n", "`Content-Length` is not a number of bytes"),
        (b"Content-Type: text/plain\r\n\r\n", "a message without a `Content-Length` header"),
        (b"Content-Length: 2\r\nContent-Length: 3\r\n\r\n", "two different `Content-Length` headers"),
        (b"X-Long: " + b"y" * 100_000 + b"\r\n\r\n", "bytes that are no message"),
    ],
    ids=["garbage", "length-not-a-number", "no-length", "two-lengths", "long-line"],
)
def test_garbage_headers_are_answered(server: Server, data: bytes, says: str) -> None:
    server.raw(data)
    error = server.error(None)
    assert error["code"] == -32600 and says in error["message"]
    server.serves()


@pytest.mark.parametrize(
    ("body", "says"),
    [
        (b"{bad}", "Expecting property name"),
        (b"\xff\xfe{}", "can't decode byte 0xff"),
        (b"", "Expecting value"),
        (b'{"jsonrpc": "2.0", "id": 1, "method": "x", "params": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", "nested"),
        (b'{"jsonrpc": "2.0", "id": ' + b"9" * 5000 + b', "method": "x"}', "5,000 digits"),
    ],
    ids=["bad-json", "not-utf8", "empty", "deep", "long-integer"],
)
def test_a_body_that_is_not_json_is_a_parse_error(server: Server, body: bytes, says: str) -> None:
    server.raw(framed(body))
    error = server.error(None)
    assert error["code"] == -32700 and says in error["message"]
    server.serves()


@pytest.mark.parametrize(
    ("message", "msg_id", "code", "says"),
    [
        ([], None, -32600, "one JSON object"),
        ({"jsonrpc": "2.0", "id": True, "method": "textDocument/hover"}, None, -32600, "a number or a string"),
        ({"jsonrpc": "1.0", "id": 8, "method": "textDocument/hover"}, 8, -32600, '"jsonrpc": "2.0"'),
        ({"jsonrpc": "2.0", "id": 9, "method": 5}, 9, -32600, "`method` of a message is a string"),
        ({"jsonrpc": "2.0"}, None, -32600, "a `method`"),
        ({"jsonrpc": "2.0", "id": "q", "method": "tnetc/nothing"}, "q", -32601, "tnetc/nothing"),
    ],
    ids=["batch", "id-bool", "jsonrpc-1", "method-int", "neither", "unknown-method"],
)
def test_a_message_that_is_not_json_rpc_is_an_invalid_request(
    server: Server, message: Any, msg_id: int | str | None, code: int, says: str
) -> None:
    server.send(message)
    error = server.error(msg_id)
    assert error["code"] == code and says in error["message"]
    server.serves()


def _params(server: Server, method: str) -> dict[str, Any]:
    document = {"uri": server.uri}
    return {
        "textDocument/hover": {"textDocument": document, "position": {"line": "one", "character": 0}},
        "textDocument/definition": {"textDocument": document, "position": {"line": -1, "character": 0}},
        "textDocument/completion": {"textDocument": 5, "position": PICK},
        "textDocument/formatting": {"textDocument": document, "options": {"tabSize": "two", "insertSpaces": True}},
        "textDocument/rename": {"textDocument": document, "position": PICK},
    }[method]


@pytest.mark.parametrize(
    ("method", "field"),
    [
        ("textDocument/hover", "position.line"),
        ("textDocument/definition", "position"),
        ("textDocument/completion", "textDocument.uri"),
        ("textDocument/formatting", "options.tabSize"),
        ("textDocument/rename", "newName"),
    ],
)
def test_a_request_with_invalid_params_gets_an_error_with_its_id(server: Server, method: str, field: str) -> None:
    server.send({"jsonrpc": "2.0", "id": 7, "method": method, "params": _params(server, method)})
    error = server.error(7)
    assert error["code"] == -32602 and f"`{method}`" in error["message"] and f"$.params.{field}" in error["message"]
    server.serves()


@pytest.mark.parametrize(
    "method", ["textDocument/hover", "textDocument/definition", "textDocument/completion", "textDocument/rename"]
)
def test_a_request_about_a_document_not_open_is_refused_unread(server: Server, method: str) -> None:
    params: dict[str, Any] = {"textDocument": {"uri": "file:///dev/zero"}, "position": {"line": 0, "character": 0}}
    if method == "textDocument/rename":
        params["newName"] = "Grab"
    server.send({"jsonrpc": "2.0", "id": "z", "method": method, "params": params})
    error = server.error("z")
    assert error["code"] == -32602 and "`file:///dev/zero` is not open" in error["message"]
    server.serves()


def test_a_notification_with_invalid_params_is_not_answered(server: Server) -> None:
    server.send({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": 5}})
    server.send({"jsonrpc": "2.0", "method": "textDocument/didChange", "params": {"textDocument": {"uri": "x"}}})
    change = {"textDocument": {"uri": "file:///nowhere.tnet", "version": 2}, "contentChanges": [{"text": "x"}]}
    server.send({"jsonrpc": "2.0", "method": "textDocument/didChange", "params": change})
    server.serves(5)  # the next reply is this request's: nothing answered the notifications


def test_requests_after_shutdown_are_refused(folder: Path) -> None:
    server = Server(folder)
    server.send({"jsonrpc": "2.0", "id": 1, "method": "shutdown"})
    assert server.reply(1)["result"] is None
    server.raw(framed(server.hover(2)))
    error = server.error(2)
    assert error["code"] == -32600 and "shutting down" in error["message"]
    server.send({"jsonrpc": "2.0", "method": "exit"})
    assert server.process.wait(15) == 0
    server.close()
