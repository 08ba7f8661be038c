"""`Span`: a region of a source file, as every finding and IR node carries it.

A module of its own, free of pydantic, so that diagnostics (and a `tnetc check` answered from
the cache) do not load the IR's models.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

if TYPE_CHECKING:
    from pydantic import GetCoreSchemaHandler
    from pydantic_core import CoreSchema


class Span(NamedTuple):
    """A region of a source file; lines and columns are 1-based, the end exclusive.

    A named tuple rather than a model: the parser makes one per node, and pydantic checks
    it by `isinstance` alone. It serialises as an object with these five fields; from JSON it
    is also read as the list of them, which the compile cache writes (`serialize_as_any`).
    """

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"

    def model_dump(self) -> dict[str, object]:
        return self._asdict()

    @classmethod
    def __get_pydantic_core_schema__(cls, source: object, handler: GetCoreSchemaHandler) -> CoreSchema:
        from pydantic_core import core_schema

        fields = {
            name: core_schema.typed_dict_field(core_schema.str_schema() if name == "file" else core_schema.int_schema())
            for name in cls._fields
        }
        from_json = core_schema.no_info_after_validator_function(
            lambda data: cls(**data), core_schema.typed_dict_schema(fields)
        )
        from_list = core_schema.no_info_after_validator_function(
            cls._make, core_schema.tuple_schema([fields[name]["schema"] for name in cls._fields])
        )
        return core_schema.json_or_python_schema(
            json_schema=core_schema.union_schema([from_json, from_list]),
            python_schema=core_schema.union_schema([core_schema.is_instance_schema(cls), from_json]),
            serialization=core_schema.plain_serializer_function_ser_schema(lambda span: span._asdict()),
        )
