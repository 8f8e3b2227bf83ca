"""File schemas as pydantic models: unknown keys are errors, and a validation error becomes
one line that names the file, the field, and (for an unknown key or a choice) the valid
choices.

Every file of the project is validated the same way: its schema here (a `Strict` model,
`parse`), then a meaning-check pass of its own module over the validated model (names
against other names, signs, the world), each failure one line in the same form
`SOURCE: FIELD: problem`. `FiniteFloat` and `is_finite_real` are the one test of "a finite
real number" (bools are not numbers); `rule` makes a check whose message is ours.
"""
from __future__ import annotations

import math
import numbers
import re
import types
import typing
from typing import Annotated, Any, Callable

from pydantic import BaseModel, BeforeValidator, AfterValidator, ConfigDict, Tag, ValidationError
from pydantic_core import PydanticCustomError


class Strict(BaseModel):
    """A table with exactly the declared keys, of exactly the declared types."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def is_finite_real(x: Any) -> bool:
    """A real number (int, float, NumPy's), not a bool, and finite."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


def problem(text: str) -> PydanticCustomError:
    """A validation failure whose message is `text` as written (`one_line` adds no input)."""
    return PydanticCustomError("rule", "{text}", {"text": text})


def _finite(x: Any) -> float:
    if not is_finite_real(x):
        raise PydanticCustomError("finite_number", "must be a finite number")
    return float(x)


def _number(x: Any) -> int | float:
    if not is_finite_real(x):
        raise PydanticCustomError("finite_number", "must be a finite number")
    return x


def _whole(x: Any) -> int:
    if not isinstance(x, numbers.Integral) or isinstance(x, bool):
        raise PydanticCustomError("whole_number", "must be a whole number")
    return int(x)


FiniteFloat = Annotated[float, BeforeValidator(_finite)]
WholeNumber = Annotated[int, BeforeValidator(_whole)]
FiniteNumber = Annotated[int | float, BeforeValidator(_number)]   # an int stays an int


def rule(test: Callable[[Any], bool], text: str | Callable[[Any], str]) -> AfterValidator:
    """A check after the type's: `test(value)` false fails with `text` (or `text(value)`)."""
    def check(value):
        if not test(value):
            raise problem(text(value) if callable(text) else text)
        return value
    return AfterValidator(check)


# --------------------------------------------------------------------- the one formatter
def _strip(tp: Any) -> tuple[Any, list]:
    """`tp` without Annotated and Optional, and the Annotated metadata met on the way."""
    meta: list = []
    while True:
        if typing.get_origin(tp) is Annotated:
            meta += list(tp.__metadata__)
            tp = tp.__origin__
            continue
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp, meta


def _tags(member: Any) -> set:
    """The tags pydantic may name a union member by."""
    _, meta = _strip(member)
    tags = {m.tag for m in meta if isinstance(m, Tag)}
    tp, _ = _strip(member)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        for f in tp.model_fields.values():
            if typing.get_origin(f.annotation) is typing.Literal:
                tags.update(typing.get_args(f.annotation))
    tags.add(getattr(tp, "__name__", str(tp)))
    return tags


def _walk(model: type[BaseModel], loc: tuple) -> tuple[list, Any]:
    """The parts of `loc` that name fields, keys and items (pydantic's union tags left
    out), and the type at its end (None where unknown)."""
    parts: list = []
    tp: Any = model
    rest = list(loc)
    while rest:
        tp, _ = _strip(tp) if tp is not None else (None, [])
        if typing.get_origin(tp) in (typing.Union, types.UnionType):   # a tag comes next
            tag = rest.pop(0)
            tp = next((m for m in typing.get_args(tp) if tag in _tags(m)), None)
            continue
        part = rest.pop(0)
        parts.append(part)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(part)) or next(
                (f for f in tp.model_fields.values() if f.alias == part), None)
            tp = field.annotation if field is not None else None
        elif typing.get_origin(tp) is dict:
            tp = typing.get_args(tp)[1]
        elif typing.get_origin(tp) in (list, tuple):
            tp = typing.get_args(tp)[0]
        else:
            tp = None
    return parts, (_strip(tp)[0] if tp is not None else None)


def field_path(parts: list) -> str:
    """`a.b[0]."x.y"`: keys joined by dots (quoted where they hold a dot), items indexed."""
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            p = f'"{p}"' if "." in str(p) else str(p)
            out += f".{p}" if out else p
    return out


def _choices(text: str) -> str:
    return ", ".join(re.findall(r"'([^']*)'", text))


def describe(error: ValidationError, model: type[BaseModel]) -> tuple[list, str]:
    """The first error of `error` (an unknown key first) as (field parts, problem)."""
    errors = error.errors()
    e = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
    parts, _ = _walk(model, tuple(e["loc"]))
    kind = e["type"]
    if kind == "extra_forbidden":
        _, inner = _walk(model, tuple(e["loc"])[:-1])
        if isinstance(inner, type) and issubclass(inner, BaseModel):
            valid = ", ".join(f.alias or n for n, f in inner.model_fields.items())
            what = getattr(inner, "what", None)
            of = f" of {what}" if isinstance(what, str) else ""
        else:
            valid, of = "none", ""
        return parts, f"unknown field{of}; valid choices are {valid}"
    if kind == "missing":
        return parts, "missing"
    if kind == "rule":
        return parts, e["msg"]
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        key = e["ctx"]["discriminator"].strip("'")
        _, union = _walk(model, tuple(e["loc"]))
        tags = [t for m in typing.get_args(union)
                for t in typing.get_args(_strip(m)[0].model_fields[key].annotation)]
        given = e["input"].get(key) if isinstance(e["input"], dict) else None
        return [*parts, key], f"{given!r}: valid choices are {', '.join(tags)}"
    if kind in ("model_type", "model_attributes_type"):
        _, inner = _walk(model, tuple(e["loc"]))
        if isinstance(inner, type) and issubclass(inner, BaseModel):
            keys = ", ".join(f.alias or n for n, f in inner.model_fields.items())
            return parts, f"{e['input']!r}: must be a table {{{keys}}}"
    if kind == "literal_error":
        return parts, f"{e['input']!r}: valid choices are {_choices(e['ctx']['expected'])}"
    if kind == "too_short":
        n = e.get("ctx", {}).get("min_length", 1)
        return parts, (f"{e.get('input')!r}: at least {'one entry' if n == 1 else f'{n} entries'}"
                       " is needed")
    if kind == "too_long":
        n = e.get("ctx", {}).get("max_length")
        return parts, f"{e.get('input')!r}: at most {n} entries"
    return parts, f"{e.get('input')!r}: {e['msg']}"


def one_line(error: ValidationError, model: type[BaseModel], source: str) -> str:
    """The first error of `error` as `SOURCE: FIELD: problem` (`FIELD: problem` without a
    source)."""
    parts, text = describe(error, model)
    field = field_path(parts)
    return f"{source}: {field}: {text}" if source else f"{field}: {text}"


def parse(model: type[BaseModel], data: Any, source: str, error: type[Exception]):
    """`model` validated from `data`; a failure raises `error` with `one_line`'s message."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise error(one_line(e, model, source)) from None
