"""Spatial cells (numpy only): grid cells (eq. 1-3), place cells (eq. 7), landmark
responses (eq. 8), frames (eq. 4-5) and rat-like random motion."""

from .frames import remapped_rate, rotation, to_global, to_local
from .grid import (GridCell, firing_centres, grid_rate, interference_rate, lattice_orientation,
                   nearest_centre_distance, phase_for_centre, phase_shift_vector, rate_profile,
                   spacing_m, to_grid_frame)
from .motion import RandomWalkSpec, Trajectory, path_stats, random_walk
from .place import PlaceCell, landmark_response, observe_landmarks, place_cell_at

__all__ = [
    "GridCell", "firing_centres", "grid_rate", "interference_rate", "lattice_orientation",
    "nearest_centre_distance", "phase_for_centre", "phase_shift_vector", "rate_profile",
    "spacing_m", "to_grid_frame", "remapped_rate", "rotation", "to_global", "to_local",
    "RandomWalkSpec", "Trajectory", "path_stats", "random_walk", "PlaceCell",
    "landmark_response", "observe_landmarks", "place_cell_at",
]
