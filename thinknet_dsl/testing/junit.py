"""JUnit XML for `tnetc test`: what CI systems (GitHub, GitLab, Jenkins, Azure) read and show.

One `<testsuite>` per FILE argument, one `<testcase>` per test (`classname` the file, `file` and
`line` where the test is declared). A test whose `assert` failed, or that could not run, has a
`<failure>` listing every failed expectation; a test whose only failures are `check`s is
`<skipped message="needs review: ...">`: CI shows it as neither passed nor failed, with the reason.
Every testcase has `<system-out>` with each expectation's verdict, and a property `tnetc.subject`
saying what the test ran against.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from thinknet_dsl.model import ir
from thinknet_dsl.testing.run import LABELS, TestResult, verdicts


def _testcase(suite: ET.Element, kb: ir.KnowledgeBase, file: str, result: TestResult) -> None:
    span = result.test.span
    attributes = {"name": result.test.name, "classname": file, "time": f"{result.seconds:.3f}"}
    if span is not None:
        attributes |= {"file": span.file, "line": str(span.line)}
    case = ET.SubElement(suite, "testcase", attributes)
    properties = ET.SubElement(case, "properties")
    ET.SubElement(properties, "property", {"name": "tnetc.subject", "value": result.source})
    if result.outcome == "fail":
        failed = verdicts(kb, result, ("fail", "review"))
        failure = ET.SubElement(case, "failure", {"message": failed[0][2], "type": "assert"})
        failure.text = "\n".join(f"{where}: {LABELS[outcome]} {text}" for where, outcome, text in failed)
    elif result.outcome == "review":
        review = "; ".join(text for _, _, text in verdicts(kb, result, ("review",)))
        ET.SubElement(case, "skipped", {"message": f"needs review: {review}"})
    out = ET.SubElement(case, "system-out")
    shown = [f"{where}: {LABELS[outcome]} {text}" for where, outcome, text in verdicts(kb, result)]
    out.text = "\n".join([f"ran against: {result.source}", *shown])


def junit_xml(suites: Sequence[tuple[str, ir.KnowledgeBase, Sequence[TestResult]]]) -> str:
    """The JUnit XML document of the results, given per file as (file, its knowledge base, its results)."""
    root = ET.Element("testsuites", {"name": "tnetc test"})
    for file, kb, results in suites:
        outcomes = [r.outcome for r in results]
        suite = ET.SubElement(
            root,
            "testsuite",
            {
                "name": file,
                "tests": str(len(results)),
                "failures": str(outcomes.count("fail")),
                "errors": "0",
                "skipped": str(outcomes.count("review")),
                "time": f"{sum(r.seconds for r in results):.3f}",
            },
        )
        for result in results:
            _testcase(suite, kb, file, result)
    for key in ("tests", "failures", "skipped"):
        root.set(key, str(sum(int(s.get(key, "0")) for s in root)))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
