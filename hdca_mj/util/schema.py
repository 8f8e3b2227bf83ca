"""File schemas as pydantic models: unknown keys are errors, and a validation error becomes
one line that names the file, the field, and (for an unknown key) the valid keys."""
from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


class Strict(BaseModel):
    """A table with exactly the declared keys, of exactly the declared types."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def _model_at(model: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        candidates = [field.annotation, *typing.get_args(field.annotation)]
        nxt = next((c for c in candidates
                    if isinstance(c, type) and issubclass(c, BaseModel)), None)
        if nxt is None:
            return None
        model = nxt
    return model


def one_line(error: ValidationError, model: type[BaseModel], source: str) -> str:
    """The first error of `error` as `SOURCE: FIELD: problem`."""
    errors = error.errors()
    e = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
    loc = tuple(e["loc"])
    field = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
    if e["type"] == "extra_forbidden":
        inner = _model_at(model, loc[:-1])
        valid = ", ".join(inner.model_fields) if inner else "none"
        return f"{source}: {field}: unknown field; valid choices are {valid}"
    if e["type"] == "missing":
        return f"{source}: {field}: missing"
    return f"{source}: {field}: {e.get('input')!r}: {e['msg']}"


def parse(model: type[BaseModel], data: Any, source: str, error: type[Exception]):
    """`model` validated from `data`; a failure raises `error` with `one_line`'s message."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise error(one_line(e, model, source)) from None
