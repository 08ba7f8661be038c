"""Loading files and imports, and merging them into one knowledge base."""

from __future__ import annotations

from pathlib import Path

import pytest

from thinknet_dsl.syntax.load import load


@pytest.fixture
def tree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Write files under tmp_path (the working directory) and return their root's path."""
    monkeypatch.chdir(tmp_path)

    def write(**files: str | bytes) -> Path:
        for name, content in files.items():
            path = tmp_path / name.replace("__", "/").replace("_tnet", ".tnet")
            path.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(content, bytes):
                path.write_bytes(content)
            else:
                path.write_text(content, encoding="utf-8")
        return tmp_path

    return write


def test_imports_are_relative_to_the_importing_file(tree) -> None:
    root = tree(
        main_tnet='domain main\nimport "lib/shared.tnet"\naction Use { requires ready effect done }',
        lib__shared_tnet='import "deeper.tnet"\npredicate ready\npredicate done',
        lib__deeper_tnet="type part",
    )
    resolution = load(root / "main.tnet")
    assert resolution.diagnostics == []
    kb = resolution.kb
    assert kb.domain.name == "main"
    assert set(kb.predicates) == {"ready", "done"} and set(kb.types) == {"part"}
    assert kb.files == ("lib/deeper.tnet", "lib/shared.tnet", "main.tnet")
    assert set(resolution.hashes) == set(kb.files)
    assert kb.predicates["ready"].span.file == "lib/shared.tnet"


def test_a_file_imported_twice_is_read_once(tree) -> None:
    root = tree(a_tnet='import "b.tnet"\nimport "c.tnet"', b_tnet='import "c.tnet"', c_tnet="type part")
    resolution = load(root / "a.tnet")
    assert resolution.diagnostics == []
    assert resolution.kb.files == ("c.tnet", "b.tnet", "a.tnet")


def test_missing_import_is_located_at_the_import(tree) -> None:
    root = tree(a_tnet='type part\nimport "nope.tnet"')
    (diagnostic,) = load(root / "a.tnet").diagnostics
    assert diagnostic.code == "TN002"
    assert (diagnostic.span.file, diagnostic.span.line, diagnostic.span.column) == ("a.tnet", 2, 8)
    assert "nope.tnet" in diagnostic.message


def test_import_cycle_names_the_chain(tree) -> None:
    root = tree(a_tnet='import "b.tnet"', b_tnet='import "a.tnet"\ntype part')
    (diagnostic,) = load(root / "a.tnet").diagnostics
    assert diagnostic.code == "TN003"
    assert diagnostic.message == "import cycle: a.tnet -> b.tnet -> a.tnet"
    assert diagnostic.span.file == "b.tnet"


def test_duplicates_across_files_point_at_the_second(tree) -> None:
    root = tree(
        a_tnet='import "b.tnet"\naction Pick { }\ntype part\nproblem p { }',
        b_tnet="task Pick { }\ntype part\nproblem p { }",
    )
    found = [(d.code, d.span.file, d.span.line) for d in load(root / "a.tnet").diagnostics]
    assert found == [("TN205", "a.tnet", 2), ("TN205", "a.tnet", 3), ("TN205", "a.tnet", 4)]


def test_the_first_declaration_wins(tree) -> None:
    root = tree(a_tnet='import "b.tnet"\naction Pick { }', b_tnet="task Pick { }")
    kb = load(root / "a.tnet").kb
    assert "Pick" in kb.tasks and "Pick" not in kb.actions


def test_builtin_type_names_are_reserved(tree) -> None:
    root = tree(a_tnet="type text\ntype part")
    (diagnostic,) = load(root / "a.tnet").diagnostics
    assert diagnostic.code == "TN211" and "`text`" in diagnostic.message


def test_domain_defaults_to_the_file_name(tree) -> None:
    root = tree(**{"my-kb_tnet": "type part"})
    assert load(root / "my-kb.tnet").kb.domain.name == "my_kb"


def test_only_the_root_domain_names_the_knowledge_base(tree) -> None:
    root = tree(a_tnet='domain app\nimport "lib.tnet"', lib_tnet="domain library\ntype part")
    assert load(root / "a.tnet").kb.domain.name == "app"


@pytest.mark.parametrize(
    ("content", "message", "line", "column"),
    [
        (b"type part\n\xff\xfe broken", "this file is not valid UTF-8 text", 2, 1),
        (b"\x00\x01\x02binary", "this is a binary file, not `.tnet` text", 1, 1),
    ],
)
def test_unreadable_bytes(tree, content: bytes, message: str, line: int, column: int) -> None:
    root = tree(a_tnet=content)
    (diagnostic,) = load(root / "a.tnet").diagnostics
    assert (diagnostic.code, diagnostic.message) == ("TN001", message)
    assert (diagnostic.span.line, diagnostic.span.column) == (line, column)


def test_a_byte_order_mark_is_accepted(tree) -> None:
    root = tree(a_tnet="\ufefftype part".encode())
    resolution = load(root / "a.tnet")
    assert resolution.diagnostics == [] and "part" in resolution.kb.types


def test_missing_root_file(tree) -> None:
    root = tree()
    (diagnostic,) = load(root / "absent.tnet").diagnostics
    assert diagnostic.code == "TN001" and diagnostic.span is None
    assert "absent.tnet" in diagnostic.message


def test_syntax_errors_in_imports_keep_broken_names(tree) -> None:
    root = tree(a_tnet='import "b.tnet"', b_tnet="action Broken(\ntype part")
    resolution = load(root / "a.tnet")
    assert [d.code for d in resolution.diagnostics] == ["TN101"]
    assert "Broken" in resolution.broken_names and "part" in resolution.kb.types
