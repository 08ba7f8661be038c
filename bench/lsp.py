"""Language-server latency: from a `didChange` to the `publishDiagnostics` of that version.

Run: `python bench/lsp.py [--lines 1000] [--edits 40] [--json out.json]`. It writes a synthetic
knowledge base of about `--lines` lines (`bench/synthetic.py`, 44 characters a line), starts
`tnetc lsp` as an editor does (a subprocess over stdio), opens the file and then, like a typist,
changes one character in a `sequence` line half-way down the file: alternately a typo (the
server reports TN201) and its fix (no diagnostics). Each change is timed from the moment it is
written to the server's standard input until the diagnostics of that document version are read
back. Reported: the median and 95th percentile of single edits, and the latency of the last of a
burst of 10 edits sent 10 ms apart (changes that arrive during a check are folded into the next).
Target (issue 6): diagnostics within 100 ms of a change for 1,000 lines.
"""

from __future__ import annotations

import argparse
import json
import queue
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from synthetic import synthetic_kb


def knowledge_base(lines: int) -> str:
    """The smallest synthetic knowledge base with at least `lines` lines."""
    words = 3
    while (text := synthetic_kb(words)).count("\n") + 1 < lines:
        words += 1
    return text


class Server:
    """`tnetc lsp` in a subprocess, with a thread that reads its messages as they come."""

    def __init__(self, cwd: Path) -> None:
        command = [sys.executable, "-m", "thinknet_dsl.cli", "lsp"]
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, cwd=cwd)
        self.messages: queue.Queue[tuple[float, dict]] = queue.Queue()
        self.next_id = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        stream = self.process.stdout
        assert stream is not None
        while True:
            length = 0
            while (header := stream.readline()) not in (b"\r\n", b""):
                if header.lower().startswith(b"content-length:"):
                    length = int(header.split(b":")[1])
            if not header:
                return
            body = json.loads(stream.read(length))
            self.messages.put((time.perf_counter(), body))

    def send(self, method: str, params: dict, request: bool = False) -> float:
        message: dict = {"jsonrpc": "2.0", "method": method, "params": params}
        if request:
            self.next_id += 1
            message["id"] = self.next_id
        data = json.dumps(message).encode()
        stdin = self.process.stdin
        assert stdin is not None
        sent = time.perf_counter()
        stdin.write(b"Content-Length: %d\r\n\r\n%s" % (len(data), data))
        stdin.flush()
        return sent

    def wait(self, match) -> tuple[float, dict]:
        while True:
            received, message = self.messages.get(timeout=30)
            if match(message):
                return received, message

    def diagnostics(self, uri: str, version: int) -> tuple[float, list]:
        received, message = self.wait(
            lambda m: (
                m.get("method") == "textDocument/publishDiagnostics"
                and m["params"]["uri"] == uri
                and m["params"].get("version") == version
            )
        )
        return received, message["params"]["diagnostics"]

    def close(self) -> None:
        self.send("shutdown", {}, request=True)
        self.wait(lambda m: m.get("id") == self.next_id)
        self.send("exit", {})
        self.process.wait(timeout=10)


def measure(lines: int, edits: int) -> dict[str, object]:
    text = knowledge_base(lines)
    rows = text.split("\n")
    target = next(i for i in range(len(rows) // 2, len(rows)) if rows[i].startswith("  sequence Act"))
    column = rows[target].index("Act") + 1  # the `c` of the first word in the pattern
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "kb.tnet"
        path.write_text(text, encoding="utf-8")
        uri = path.as_uri()
        server = Server(Path(folder))
        server.send("initialize", {"processId": None, "rootUri": Path(folder).as_uri(), "capabilities": {}}, True)
        server.wait(lambda m: m.get("id") == server.next_id)
        server.send("initialized", {})
        document = {"uri": uri, "languageId": "tnet", "version": 1, "text": text}
        opened = server.send("textDocument/didOpen", {"textDocument": document})
        received, found = server.diagnostics(uri, 1)
        assert not found, found[:3]
        first = received - opened
        version = 1

        def change(text: str, start: tuple[int, int], end: tuple[int, int]) -> float:
            nonlocal version
            version += 1
            span = {"start": {"line": start[0], "character": start[1]}, "end": {"line": end[0], "character": end[1]}}
            params = {
                "textDocument": {"uri": uri, "version": version},
                "contentChanges": [{"range": span, "text": text}],
            }
            return server.send("textDocument/didChange", params)

        def retype(letter: str) -> float:
            return change(letter, (target, column), (target, column + 1))

        latencies = []
        for number in range(edits):
            typo = number % 2 == 0
            sent = retype("x" if typo else "c")
            received, found = server.diagnostics(uri, version)
            assert bool(found) == typo, found[:3]
            latencies.append(received - sent)
            time.sleep(0.05)
        lines_moved = []
        for number in range(edits):
            # Enter, then Backspace, at the start of the line: every declaration below moves
            enter = number % 2 == 0
            sent = change("\n", (target, 0), (target, 0)) if enter else change("", (target, 0), (target + 1, 0))
            received, found = server.diagnostics(uri, version)
            assert not found, found[:3]
            lines_moved.append(received - sent)
            time.sleep(0.05)
        for number in range(10):
            sent = retype("x" if number % 2 == 0 else "c")
            time.sleep(0.01)
        received, found = server.diagnostics(uri, version)
        assert not found, found[:3]
        server.close()
    latencies.sort()
    lines_moved.sort()
    return {
        "lines": len(rows),
        "bytes": len(text.encode()),
        "open_ms": round(first * 1000, 1),
        "edits": edits,
        "median_ms": round(statistics.median(latencies) * 1000, 1),
        "p95_ms": round(latencies[max(0, round(0.95 * len(latencies)) - 1)] * 1000, 1),
        "max_ms": round(latencies[-1] * 1000, 1),
        "newline_median_ms": round(statistics.median(lines_moved) * 1000, 1),
        "newline_p95_ms": round(lines_moved[max(0, round(0.95 * len(lines_moved)) - 1)] * 1000, 1),
        "burst_last_ms": round((received - sent) * 1000, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--lines", type=int, default=1000)
    parser.add_argument("--edits", type=int, default=40)
    parser.add_argument("--json", type=Path, default=None, help="Also write the figures here.")
    arguments = parser.parse_args()
    row = measure(arguments.lines, arguments.edits)
    for key, value in row.items():
        print(f"{key:>14}: {value}")
    if arguments.json:
        arguments.json.write_text(json.dumps(row, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
