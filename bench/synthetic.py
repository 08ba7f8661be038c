"""Synthetic knowledge bases of a given number of task words, for benchmarks.

The shape follows real knowledge bases: a manager task on top, layers of decomposable
tasks whose patterns use repetition, alternation and argument binding, and actions
with typed parameters, descriptions, `requires` and `effect` at the leaves.
"""

from __future__ import annotations


def synthetic_kb(words: int) -> str:
    """Source text of a valid knowledge base with `words` task words (a third are tasks)."""
    tasks = max(1, words // 3)
    actions = words - tasks
    out = [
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
    for a in range(actions):
        out += [
            f"/// Action number {a}: move one item and mark it handled.",
            f'action Act{a}(i: item "the single item to handle", p: place "where it goes", note: text = "" "why") {{',
            "  requires hand_empty, at(i, p)",
            "  effect   done(i), not hand_empty",
            f"  skill    arm.op{a % 17}(i, p)",
            "}",
            "",
        ]
    for t in range(tasks):
        # Tasks form a binary tree under the manager's Task0 (every task reachable, every one
        # bottoming out); each also uses three actions.
        later = [f"Task{c}" for c in (2 * t + 1, 2 * t + 2) if c < tasks]
        leaves = [f"Act{(3 * t + k) % actions}" for k in range(3)]
        children = list(dict.fromkeys(later + leaves))
        a, b, c = leaves[0], leaves[1], leaves[2]
        sub = later[0] if later else a
        out += [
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
    out += ["manager Task0", ""]
    return "\n".join(out)
