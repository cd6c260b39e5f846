"""The one lookup of the package's registries of engines and backends: a table maps a
name to ``"module:attribute"``, and only the entry asked for is imported."""

from __future__ import annotations

import importlib


def load_entry(table: dict[str, str], name: str, what: str):
    """The attribute that ``table[name]`` names, its module imported now; an unknown name
    raises ``ValueError`` naming ``what`` and the known names."""
    try:
        target = table[name]
    except KeyError:
        raise ValueError(f"unknown {what} {name!r}; known: {', '.join(sorted(table))}") from None
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)
