"""The encoder: sensor values to every neuron's drive, from the experiment's bindings.

Per tick: the target rate of each input neuron (:mod:`snn_rat.interface.coding`), then
the drive that makes its LIF fire at that rate.  Neurons with no input binding get 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis import square_edges
from ..analysis.ratemap import ideal_rate_map
from ..model.circuit import CircuitSpec, LifParams
from ..spatial import GridCell
from ..spatial.grid import GridPopulation
from ..spatial.place import PlaceCell
from .bindings import Bindings, InputBinding
from .coding import drive, ramp_rate


@dataclass(frozen=True)
class MapTransform:
    """A coherent realignment of the spatial map (a context's, ``[contexts.NAME]``): the
    grid inputs read ``p' = R(rotation_deg) p + shift_m`` for the pose ``p`` (m, arena
    frame; ``rotation_deg`` counter-clockwise).  Every grid module turns and shifts
    together, so the place fields the grid cells drive remap globally, as rats' do between
    rooms (Fyhn et al. 2007, Nature 446:190: grid realignment with hippocampal remapping;
    Bostock, Muller & Kubie 1991; Leutgeb et al. 2005).  It is given, not inferred from the
    senses."""

    rotation_deg: float = 0.0
    shift_m: tuple[float, float] = (0.0, 0.0)

    @property
    def identity(self) -> bool:
        return self.rotation_deg == 0 and tuple(self.shift_m) == (0.0, 0.0)

    def apply(self, pose_xy) -> tuple[float, float]:
        """``R p + shift`` of a point ``(x, y)`` (m)."""
        a = math.radians(self.rotation_deg)
        c, s = math.cos(a), math.sin(a)
        x, y = float(pose_xy[0]), float(pose_xy[1])
        return c * x - s * y + self.shift_m[0], s * x + c * y + self.shift_m[1]


@dataclass(frozen=True)
class Encoder:
    """Everything the encoders need, precomputed once from a circuit and its bindings."""

    n: int
    grid_idx: np.ndarray
    grid_cells: tuple[GridCell, ...]
    vibration: tuple[tuple[int, InputBinding], ...]   # neuron index, its binding (a ramp)
    color: tuple[tuple[int, InputBinding], ...]       # neuron index, its binding (colour, ramp)
    lif: tuple[LifParams, ...]
    dt_s: float | None = None   # the neurons' time step: drives for a neuron on that grid

    @classmethod
    def from_bindings(cls, spec: CircuitSpec, bindings: Bindings, dt_s: float | None = None) -> "Encoder":
        """``dt_s``: the time step the neurons run at (the circuit's by default)."""
        grids = bindings.of_channel("grid")
        b = bindings.inputs
        cells = tuple(GridCell(b[g].grid[0], math.radians(b[g].grid[1]), (b[g].grid[2], b[g].grid[3]),
                               kappa=b[g].kappa, zeta=b[g].zeta, r_max=b[g].rate_max_hz) for g in grids)
        vib = tuple((spec.index(k), b[k]) for k in bindings.of_channel("vibration"))
        col = tuple((spec.index(k), b[k]) for k in bindings.of_channel("color"))
        return cls(n=len(spec.neurons), grid_idx=np.array([spec.index(g) for g in grids], dtype=int),
                   grid_cells=cells, vibration=vib, color=col,
                   lif=tuple(nrn.lif(spec.lif) for nrn in spec.neurons),
                   dt_s=spec.dt_s if dt_s is None else dt_s)

    def __post_init__(self):
        lif = self.lif
        object.__setattr__(self, "_grid", GridPopulation(self.grid_cells))
        object.__setattr__(self, "_lif", {k: np.array([getattr(p, k) for p in lif], dtype=float)
                                          for k in ("tau_m_s", "v_rest", "v_threshold", "v_reset", "refractory_s")})

    def rates(self, pose_xy, vibration_peak: float, color_fractions: dict[str, float],
              vibration_on: bool = True, map_transform: MapTransform | None = None) -> np.ndarray:
        """Target rate (Hz) of every neuron, spec order; unbound neurons get 0.
        ``pose_xy`` (m) is what the grid neurons read, through ``map_transform`` when
        given (a context's realigned map); ``color_fractions``: colour ->
        fraction of the frame, and ``"<colour>/left"`` / ``"<colour>/right"`` -> that of
        the half frame, for hemifield inputs (:attr:`InputBinding.key`); ``vibration_on =
        False`` silences the vibration inputs (a test phase)."""
        r = np.zeros(self.n)
        if len(self.grid_idx):
            r[self.grid_idx] = self._grid.rates(pose_xy if map_transform is None else map_transform.apply(pose_xy))
        if vibration_on:
            for k, b in self.vibration:
                r[k] = ramp_rate(vibration_peak, b.threshold_m_s2, b.saturation_m_s2, b.rate_min_hz, b.rate_max_hz)
        for k, b in self.color:
            r[k] = ramp_rate(color_fractions.get(b.key, 0.0), b.fraction_min, b.fraction_max, b.rate_min_hz,
                             b.rate_max_hz)
        return r

    def drives(self, rates: np.ndarray) -> np.ndarray:
        """Drive ``I`` of every neuron for the target rates: :func:`~snn_rat.interface.coding.drive_for_rate` with each
        neuron's own LIF parameters and the time step, over all neurons at once."""
        p = self._lif
        return drive(rates, p["refractory_s"], p["tau_m_s"], p["v_threshold"], p["v_reset"], p["v_rest"], self.dt_s)


def place_grid_inputs(circuit: CircuitSpec, bindings: Bindings) -> dict[int, list[str]]:
    """Each place neuron's index -> the names of the grid neurons (those the bindings drive
    from a ``grid`` channel) that project onto it."""
    grid = set(bindings.of_channel("grid"))
    out: dict[int, list[str]] = {}
    for syn in circuit.synapses:
        k = circuit.index(syn.post)
        if syn.pre in grid and circuit.neurons[k].group == "place":
            out.setdefault(k, []).append(syn.pre)
    return out


def place_field_centres(circuit: CircuitSpec, bindings: Bindings, encoder: Encoder, radius_m: float,
                        bin_m: float = 0.01) -> tuple[tuple[int, float, float], ...]:
    """Where each place neuron's field lies in the rate model: ``(neuron, x, y)`` (m) per
    place neuron with grid inputs, the peak inside ``radius_m``, on ``bin_m`` bins, of the
    summed rates of its grid inputs as the encoder codes them (:class:`snn_rat.spatial.place.PlaceCell`)."""
    cell = {circuit.neurons[int(i)].name: c for i, c in zip(encoder.grid_idx, encoder.grid_cells)}
    edges = square_edges(radius_m, bin_m)
    out = []
    for k, pre in sorted(place_grid_inputs(circuit, bindings).items()):
        rm = ideal_rate_map(PlaceCell(tuple(cell[g] for g in pre)).drive, edges, mask_radius_m=radius_m)
        i, j = np.unravel_index(np.nanargmax(rm.rate), rm.rate.shape)
        out.append((k, float(rm.centres[0][i]), float(rm.centres[1][j])))
    return tuple(out)
