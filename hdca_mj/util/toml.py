"""Merging TOML tables: one table's keys laid over another's, tables within tables merged key
by key.

Every merge of the package is this one function; callers differ only in two rules, given as
arguments: what a key the base lacks does (`on_new`: taken as it is by default; the domain's
overrides reject most such keys), and what a value that does not merge table into table
becomes (`on_leaf`: the new value by default). The two leaf rules of the domain file's
{value, unit, why} parameters are here too: `keep_parameter_table` (a bare number replaces the
`value` of a parameter table, its unit and why kept) and `unwrap_value` ({"value": x} over a
bare number or a table that is not merged becomes x).
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

# on_new(field, key, value, base): the value a key that `base` lacks takes (or raises).
NewKey = Callable[[str, str, Any, Mapping], Any]
# on_leaf(field, old, new): the merged value where `old` and `new` are not both tables.
Leaf = Callable[[str, Any, Any], Any]


def deep_merge(base: Mapping, over: Mapping, *, on_new: NewKey | None = None,
               on_leaf: Leaf | None = None, field: str = "") -> dict:
    """`over` merged into `base` (neither is changed): where both hold a table under a key the
    two merge, recursively; anywhere else `over`'s value replaces `base`'s.

    `field` is the dotted name of `base` (for messages; "" at the top); `on_new` and `on_leaf`
    are called with the dotted name of the table that holds the key (see the module's text).
    """
    out = dict(base)
    for key, value in over.items():
        sub = f"{field}.{key}" if field else key
        if key not in base:
            out[key] = value if on_new is None else on_new(field, key, value, base)
            continue
        old = base[key]
        if isinstance(old, Mapping) and isinstance(value, Mapping):
            out[key] = deep_merge(old, value, on_new=on_new, on_leaf=on_leaf, field=sub)
        else:
            out[key] = value if on_leaf is None else on_leaf(sub, old, value)
    return out


def keep_parameter_table(field: str, old: Any, new: Any) -> Any:
    """A leaf rule: a bare value over a {value, unit, why} table replaces only its value."""
    if isinstance(old, Mapping) and set(old) == {"value", "unit", "why"}:
        return {**old, "value": new}
    return new


def unwrap_value(field: str, old: Any, new: Any) -> Any:
    """A leaf rule: {"value": x} over a value that is there (and does not merge as a table)
    becomes the bare x."""
    if isinstance(new, Mapping) and set(new) == {"value"} and old is not None:
        return new["value"]
    return new
