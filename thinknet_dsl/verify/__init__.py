"""Plan verification: flat plans and task trees checked against a knowledge base and a problem.

`plan` reads plan and run files, `execute` runs a flat plan with STRIPS semantics, `crosscheck`
asks unified-planning's validator for a second opinion, `decompose` reads the knowledge base as a
grammar (tree checks, and Earley parsing of flat plans), `report` puts it all together for
`tnetc verify`. Nothing here imports unified-planning before a plan is cross-checked.
"""
