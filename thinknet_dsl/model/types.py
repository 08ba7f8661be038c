"""Which types and literals fit where: the one definition the checker, the verifier and the runtime share."""

from __future__ import annotations

from thinknet_dsl.model import ir


def _known_type(kb: ir.KnowledgeBase, ref: ir.TypeRef) -> bool:
    return ref.name in ir.BUILTIN_TYPES or ref.name in kb.types


def type_fits(kb: ir.KnowledgeBase, actual: ir.TypeRef, expected: ir.TypeRef) -> bool:
    """Whether a value of type `actual` may be passed where `expected` is wanted.

    `int` fits `float`, an object type fits its ancestors, lists fit item-wise. Undeclared
    types fit anything: their declaration is reported once, not at every use.
    """
    if not (_known_type(kb, actual) and _known_type(kb, expected)):
        return True
    if actual.name in kb.types or expected.name in kb.types:
        return actual.name in kb.types and expected.name in kb.types and kb.is_subtype(actual.name, expected.name)
    if expected.name == "float":
        return actual.name in ("int", "float")
    if actual.name != expected.name:
        return False
    return actual.item is None or expected.item is None or type_fits(kb, actual.item, expected.item)


def literal_fits(kb: ir.KnowledgeBase, value: ir.LiteralValue, expected: ir.TypeRef, names_objects: bool) -> bool:
    """Whether a literal fits a type; with `names_objects`, a string may name an object."""
    name = expected.name
    if name == "text":
        return isinstance(value, str)
    if name == "bool":
        return isinstance(value, bool)
    if name in ("int", "float"):
        numbers = (int,) if name == "int" else (int, float)
        return isinstance(value, numbers) and not isinstance(value, bool)
    if name == "list":
        item = expected.item
        return isinstance(value, list) and (
            item is None or all(literal_fits(kb, v, item, names_objects) for v in value)
        )
    if name in kb.types:
        return names_objects and isinstance(value, str)
    return True


def literal_kind(value: ir.LiteralValue) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return type(value).__name__
    return "a list" if isinstance(value, list) else "text"
