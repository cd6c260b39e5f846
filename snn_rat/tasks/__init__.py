"""Experiment kinds, registered once: the ``kind`` of an experiment file names its task.

Each entry is the module that defines ``TASK`` (a :class:`~snn_rat.tasks.base.Task`);
modules load on first use, so the registry itself is light.  Adding a kind: a module with
its ``TASK`` and one line here.
"""

from __future__ import annotations

import importlib

from .base import Task

REGISTRY = {
    "closed_loop": "snn_rat.tasks.closed_loop",
    "grid_cell_fields": "snn_rat.tasks.grid_fields",
    "world_demo": "snn_rat.tasks.world_demo",
}
# earlier names of a kind, still accepted in experiment files and run folders
ALIASES = {"associative_learning": "closed_loop"}


def kinds() -> list[str]:
    return sorted(REGISTRY) + sorted(ALIASES)


def get_task(kind: str) -> Task:
    """The task of ``kind`` (or of an alias); ``KeyError`` names the known kinds."""
    name = ALIASES.get(kind, kind)
    if name not in REGISTRY:
        raise KeyError(f"no experiment kind {kind!r}; known: {', '.join(kinds())}")
    return importlib.import_module(REGISTRY[name]).TASK


__all__ = ["ALIASES", "REGISTRY", "Task", "get_task", "kinds"]
