"""Divergence-free SPH ("dfsph", Bender & Koschier 2015, 2017) in SI units
(docs/models/dfsph.md)."""

from sphcli.models.dfsph.spec import SPEC

__all__ = ["SPEC"]
