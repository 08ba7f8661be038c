"""Where prompt templates come from, and one digest of every template a compile may read.

Apart from `prompt` (which loads jinja2 and the IR's models) so that an unchanged compile can tell
that its prompts are current without either: the digest covers the shipped templates and, when
given, every file and symbolic link under the user's templates folder, so that a change to any
template a prompt could include changes it.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from thinknet_dsl.base.fileio import read_bytes
from thinknet_dsl.base.resources import data_folder


def shipped_folder() -> Path:
    """The templates shipped with tnetc."""
    return data_folder("templates")


def templates_digest(folder: Path | None) -> str:
    """The SHA-256 (hex) of the shipped templates and of everything under `folder`, the user's."""
    digest = hashlib.sha256()
    for name, content in (*_shipped(shipped_folder(), ""), *(_folder(folder) if folder is not None else ())):
        digest.update(f"{len(name)}:{name}:{len(content)}:".encode("utf-8", "surrogateescape") + content)
    return digest.hexdigest()


def _shipped(folder: Path, prefix: str) -> list[tuple[str, bytes]]:
    found: list[tuple[str, bytes]] = []
    for entry in sorted(folder.iterdir(), key=lambda entry: entry.name):
        if entry.is_dir():
            found += _shipped(entry, f"{prefix}{entry.name}/")
        elif entry.is_file():
            found.append((f"shipped {prefix}{entry.name}", entry.read_bytes()))
    return found


def _folder(folder: Path) -> list[tuple[str, bytes]]:
    """Each regular file under the real folder with its content (or why it cannot be read), and
    each symbolic link with where it points: what `prompt.FolderTemplates` can read by a name."""
    found: list[tuple[str, bytes]] = []
    real = os.path.realpath(folder)
    for parent, subfolders, names in os.walk(real):
        subfolders.sort()
        for name in sorted([*names, *(s for s in subfolders if os.path.islink(os.path.join(parent, s)))]):
            path = os.path.join(parent, name)
            shown = "user " + os.path.relpath(path, real)
            if os.path.islink(path):
                found.append((shown, b"link to " + os.fsencode(os.readlink(path))))
                continue
            try:
                found.append((shown, b"file " + read_bytes(path)))
            except OSError as error:  # a FIFO, a device, a file over the size limit: it is not read
                found.append((shown, f"unreadable {error.strerror}".encode()))
    return found
