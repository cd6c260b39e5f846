"""The closed loop: owns the tick (observe, perceive, decode, encode, drive, record, step)."""

from .closed_loop import ClosedLoop, Interrupted, PhaseFailed, describe

__all__ = ["ClosedLoop", "Interrupted", "PhaseFailed", "describe"]
