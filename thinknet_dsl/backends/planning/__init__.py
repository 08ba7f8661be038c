"""The planning backend: the knowledge base as unified-planning problems, PDDL/HDDL files and plans.

`build` makes the unified-planning objects (flat and hierarchical), `hierarchy` reads the task
hierarchy as HTN methods, `names` keeps where every name came from, `export` writes PDDL/HDDL
with unified-planning's writer and `solve` runs its engines. None of these modules imports
unified-planning before one of their functions runs.
"""
