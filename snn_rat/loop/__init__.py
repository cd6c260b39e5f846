"""The closed loop: owns the tick (observe, perceive, decode, encode, drive, record, step)."""

from .closed_loop import ClosedLoop, Interrupted

__all__ = ["ClosedLoop", "Interrupted"]
