"""Weakly compressible SPH ("wcsph") in SI units (docs/models/wcsph.md)."""

from sphcli.models.wcsph.spec import SPEC

__all__ = ["SPEC"]
