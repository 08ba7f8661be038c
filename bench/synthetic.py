"""Synthetic knowledge bases of a given number of task words, for benchmarks.

The shape follows real knowledge bases: a manager task on top, layers of decomposable
tasks whose patterns use repetition, alternation and argument binding, and actions
with typed parameters, descriptions, `requires` and `effect` at the leaves.
"""

from __future__ import annotations

from pathlib import Path

#: Task words per file in `write_synthetic`: well under the tokens tnetc reads in one file.
WORDS_PER_FILE = 1000


def _header(words: int) -> list[str]:
    return [
        f'domain synthetic_{words} "A generated knowledge base of {words} task words."',
        "",
        'type item "Something the robot handles."',
        'type place "Somewhere an item can be."',
        "type tool : item",
        "predicate at(i: item, p: place)",
        "predicate hand_empty",
        "predicate done(i: item)",
        "",
    ]


def _declarations(words: int) -> list[str]:
    """The task words' declarations, each with the blank line after it."""
    tasks = max(1, words // 3)
    actions = words - tasks
    out = []
    for a in range(actions):
        out.append(
            "\n".join(
                [
                    f"/// Action number {a}: move one item and mark it handled.",
                    f'action Act{a}(i: item "the single item to handle", p: place "where it goes",'
                    ' note: text = "" "why") {',
                    "  requires hand_empty, at(i, p)",
                    "  effect   done(i), not hand_empty",
                    f"  skill    arm.op{a % 17}(i, p)",
                    "}",
                    "",
                ]
            )
        )
    for t in range(tasks):
        # Tasks form a binary tree under the manager's Task0 (every task reachable, every one
        # bottoming out); each also uses three actions.
        later = [f"Task{c}" for c in (2 * t + 1, 2 * t + 2) if c < tasks]
        leaves = [f"Act{(3 * t + k) % actions}" for k in range(3)]
        children = list(dict.fromkeys(later + leaves))
        a, b, c = leaves[0], leaves[1], leaves[2]
        sub = later[0] if later else a
        out.append(
            "\n".join(
                [
                    f"/// Task number {t}: decompose into the handling of each item.",
                    f'task Task{t}(i: item "the item to work on", p: place "the target place",'
                    ' goal: text "what to achieve") {',
                    f'  "Plan the steps that take the item to the target place for task {t}."',
                    f"  subtasks {', '.join(children)}",
                    f"  sequence {a}(i, p) ({b}(i, p) | {c}(i, p))? {sub}(i, p){{1,3}}",
                    f"  sequence {c}(i, p)+" + (f" {later[1]}(i, p)?" if len(later) > 1 else ""),
                    '  rule     "Handle one item per step; restate counts explicitly."',
                    '  clarify  goal "Restate the goal with explicit counts and positions."',
                    "}",
                    "",
                ]
            )
        )
    return out


def synthetic_kb(words: int) -> str:
    """Source text of a valid knowledge base with `words` task words (a third are tasks)."""
    return "\n".join([*_header(words), *_declarations(words), "manager Task0", ""])


def write_synthetic(words: int, folder: Path, per_file: int = WORDS_PER_FILE) -> Path:
    """The knowledge base of `synthetic_kb(words)` written into `folder` as a root file that
    imports parts of `per_file` task words each (one file alone may not hold 10,000); returns the
    root file."""
    declarations = _declarations(words)
    parts = [declarations[start : start + per_file] for start in range(0, len(declarations), per_file)]
    imports = [f'import "part_{n}.tnet"' for n in range(len(parts))]
    for n, part in enumerate(parts):
        (folder / f"part_{n}.tnet").write_text("\n".join(part), encoding="utf-8")
    root = folder / f"kb_{words}.tnet"
    root.write_text("\n".join([*_header(words), *imports, "", "manager Task0", ""]), encoding="utf-8")
    return root
