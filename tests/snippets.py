"""Small knowledge bases more than one test file plans with."""

#: Two task nodes: `Top` expands to `Sub`, `Sub` to the action `Act`.
TWO_NODES = """
predicate done
action Act { effect done }
task Sub { subtasks Act  sequence Act }
task Top { subtasks Sub  sequence Sub }
manager Top
problem p { goal { done } }
"""

#: `Top` expands to `Sub`, `Sub` to the action `Act`; the planner group `cheap` names its own model
#: for `Sub` (routing sends its nodes there).
ROUTED = """
predicate done
action Act { effect done }
task Sub { subtasks Act  sequence Act }
task Top { subtasks Sub  sequence Sub }
manager Top
planner cheap { tasks Sub  model "small-model" }
problem p { goal { done } }
"""

#: One error, TN201 at 6:12: `PickPrt` is misspelt (the cache must never hide it).
BROKEN = """\
type part
predicate hand_empty
predicate holding(p: part)
action PickPart(p: part) { requires hand_empty effect holding(p) }
task Assemble(p: part) {
  subtasks PickPrt
  sequence PickPrt(p)
}
manager Assemble
"""
