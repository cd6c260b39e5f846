"""Exporters, one format each: ``nir`` (the circuit for neuromorphic toolchains)."""
