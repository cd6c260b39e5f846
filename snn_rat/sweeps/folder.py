"""The sweep folder and its guard: what may be written into, and one sweep at a time.

A sweep writes only into a folder that is absent, empty, or already a sweep's (it holds
the marker file ``DIR/.snn-rat-sweep``): a folder of anything else is never written
into.  One sweep at a time uses a folder: an exclusive ``flock`` on ``DIR/.sweep.lock``
for the sweep's lifetime.
"""

from __future__ import annotations

from pathlib import Path

from .plan import SweepError

MARKER = ".snn-rat-sweep"
LOCK = ".sweep.lock"


class FolderLock:
    """An exclusive ``flock`` on ``DIR/.sweep.lock`` for the sweep's lifetime."""

    def __init__(self, folder: Path):
        self.path = folder / LOCK
        self.fh = None

    def __enter__(self):
        import fcntl

        self.fh = open(self.path, "a+")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            raise SweepError(f"{self.path.parent}: another sweep is using this folder") from None
        return self

    def __exit__(self, *exc):
        self.fh.close()


def prepare_folder(out: Path) -> None:
    """``out`` must be absent, empty, or a sweep folder (it holds the marker file): a
    folder of anything else is never written into."""
    if out.exists():
        if not out.is_dir():
            raise SweepError(f"{out}: exists and is not a folder; choose another --out")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise SweepError(f"{out}: folder is not empty and holds no sweep; refusing to write into it "
                             f"(choose another --out)")
    out.mkdir(parents=True, exist_ok=True)
    marker = out / MARKER
    if not marker.exists():
        marker.write_text("snn-rat sweep folder: runs/, results.csv, sweep.json, figures/\n")
