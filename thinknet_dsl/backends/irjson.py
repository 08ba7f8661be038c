"""The IR as JSON (`tnetc compile --target json`), in the shape `tnetc schema` describes."""

from __future__ import annotations

import json

from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.base.output import write_file


@target("json", "the resolved knowledge base (the IR) as JSON")
def ir_json_target(job: Job) -> Emitted:
    path = job.out / f"{job.kb.domain.name}.ir.json"
    write_file(path, json.dumps(job.kb.model_dump(mode="json"), indent=2, ensure_ascii=False) + "\n")
    return Emitted([path])
