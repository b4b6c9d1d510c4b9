"""The thesis model ("ddr"): double density relaxation (docs/models/ddr.md)."""

from sphcli.models.ddr.spec import SPEC

__all__ = ["SPEC"]
