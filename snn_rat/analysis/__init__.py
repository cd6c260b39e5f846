"""Analysis as the field does it: rate maps, autocorrelograms, gridness, spatial information."""

from .behaviour import distance_to_arc, onsets, zone_entries
from .grid import GridStats, autocorrelogram, grid_stats, local_peaks, rotate
from .place import (Field, PlaceCellStats, best_rotation, gaussian_field_information, map_correlation,
                    place_cell_stats, place_fields, skaggs_information, spike_ticks)
from .ratemap import (RateMap, field_fraction, ideal_rate_map, peak_to_mean, rate_map, smooth,
                      square_edges)

__all__ = ["distance_to_arc", "onsets", "zone_entries", "GridStats", "autocorrelogram", "grid_stats", "local_peaks", "rotate", "Field",
           "gaussian_field_information", "place_fields", "skaggs_information", "PlaceCellStats",
           "best_rotation", "map_correlation", "place_cell_stats", "spike_ticks", "RateMap",
           "field_fraction", "ideal_rate_map", "peak_to_mean", "rate_map", "smooth", "square_edges"]
