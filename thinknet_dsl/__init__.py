"""thinknet-dsl: expert task knowledge (`.tnet`) compiled to LLM prompts, reply schemas and
planning files; `tnetc` is its command line. From Python:

    import thinknet_dsl as tnet

    compilation = tnet.compile_file("examples/assembly.tnet")  # load, check, cache
    for finding in compilation.diagnostics:                    # tnet.Diagnostic: code, span, message
        print(finding.code, finding.span, finding.message)
    kb = compilation.kb                                        # the IR: a tnet.ir.KnowledgeBase
    tnet.targets()["prompt"].emit(tnet.Job(kb, Path("out")))   # any compile target

`load` parses and resolves without checking. Each name is imported when first used, so
`import thinknet_dsl` alone costs nothing.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Each public name and the module it comes from.
_EXPORTS = {
    "compile_file": "thinknet_dsl.compiler",
    "Compilation": "thinknet_dsl.compiler",
    "load": "thinknet_dsl.syntax.load",
    "Diagnostic": "thinknet_dsl.diagnostics",
    "CODES": "thinknet_dsl.diagnostics.codes",
    "targets": "thinknet_dsl.backends.targets",
    "Job": "thinknet_dsl.backends.targets",
}

__all__ = ["CODES", "Compilation", "Diagnostic", "Job", "compile_file", "ir", "load", "targets"]

if TYPE_CHECKING:
    from thinknet_dsl.backends.targets import Job, targets
    from thinknet_dsl.compiler import Compilation, compile_file
    from thinknet_dsl.diagnostics import Diagnostic
    from thinknet_dsl.diagnostics.codes import CODES
    from thinknet_dsl.model import ir
    from thinknet_dsl.syntax.load import load


def __getattr__(name: str) -> Any:
    if name == "ir":
        return importlib.import_module("thinknet_dsl.model.ir")
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'thinknet_dsl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
