"""Paths of the nodes of a tree of any depth, in memory linear in the tree.

A node's path names every step from its root (`LOAD/4:PlanAssembly/2:AssembleParts`,
`$.tree.children[3].children[1]`), so the paths of a tree 20,000 deep would hold 20,000²/2
segments. A `Trail` keeps its first and its last `KEEP` segments; a path of more than
`2 * KEEP` segments is written with how many it leaves out and a digest of them all between
the two, so that it stays unique. Every tree a run file can hold (at most 254 levels) keeps
whole paths.
"""

from __future__ import annotations

import hashlib

#: The segments a long path keeps at each end.
KEEP = 128


class Trail:
    """A path from a root, one segment (with its separator: `/2:Pick`, `.children[1]`) per level."""

    __slots__ = ("depth", "digest", "head", "tail")

    def __init__(self, root: str) -> None:
        self.head = root
        self.tail: tuple[str, ...] = ()
        self.depth = 1
        self.digest = _digest(b"", root)

    def child(self, segment: str) -> Trail:
        """The path one level down, through `segment`."""
        child = Trail.__new__(Trail)
        child.depth = self.depth + 1
        child.digest = _digest(self.digest, segment)
        if self.depth < KEEP:
            child.head, child.tail = self.head + segment, ()
        else:
            child.head, child.tail = self.head, (*self.tail, segment)[-KEEP:]
        return child

    def __str__(self) -> str:
        if self.depth <= 2 * KEEP:
            return self.head + "".join(self.tail)
        left_out = self.depth - 2 * KEEP
        return f"{self.head}…{left_out} levels, {self.digest.hex()}…{''.join(self.tail)}"


def _digest(before: bytes, segment: str) -> bytes:
    return hashlib.blake2b(before + segment.encode("utf-8", "surrogatepass"), digest_size=6).digest()
