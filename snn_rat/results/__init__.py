"""The typed run result and the run folder: schema, atomic writes, lazy loading."""

from .store import Run, RunError, atomic_write, load_run

__all__ = ["Run", "RunError", "atomic_write", "load_run"]
