"""Plan verification: flat plans and task trees checked against a knowledge base and a problem.

`plan` reads plan and run files into the one task-tree model (`Node`), `problem` holds a problem's
context (its object index, the task grammar, the makers of each predicate: built once, shared by
every component), `execute` runs a flat plan with STRIPS semantics, `crosscheck` asks
unified-planning's validator for a second opinion, `grammar` reads the knowledge base as a grammar
and `decompose` checks trees and parses flat plans by it (Earley), `report` puts it all together
for `tnetc verify`. Nothing here imports unified-planning before a plan is cross-checked.
"""
