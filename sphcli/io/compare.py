"""Per-field comparison of two trajectory files (used by `sphcli compare` and the
snapshot regression tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphcli.io.reader import Trajectory


@dataclass
class FieldDiff:
    name: str
    ok: bool
    max_abs: float
    max_rel: float
    note: str = ""

    def line(self) -> str:
        mark = "ok  " if self.ok else "DIFF"
        tail = f"  ({self.note})" if self.note else ""
        return f"{mark} {self.name}: max abs {self.max_abs:.3g}, max rel {self.max_rel:.3g}{tail}"


def compare_files(a: str, b: str, rtol: float = 1e-7, atol: float = 0.0,
                  exact: bool = False) -> list[FieldDiff]:
    """Compare every time-dependent dataset. Within tolerance means
    |a - b| <= atol + rtol |b| elementwise (numpy.isclose); `exact` means bitwise equal."""
    out: list[FieldDiff] = []
    with Trajectory(a) as ta, Trajectory(b) as tb:
        da, db = ta.datasets(), tb.datasets()
        for name in sorted(set(da) | set(db)):
            if name not in da or name not in db:
                where = b if name not in db else a
                out.append(FieldDiff(name, False, np.inf, np.inf, f"missing in {where}"))
                continue
            xa = ta.values(name)
            xb = tb.values(name)
            if xa.shape != xb.shape:
                out.append(FieldDiff(name, False, np.inf, np.inf,
                                     f"shape {xa.shape} vs {xb.shape}"))
                continue
            fa = xa.astype(np.float64)
            fb = xb.astype(np.float64)
            with np.errstate(invalid="ignore", divide="ignore"):
                diff = np.abs(fa - fb)
                rel = diff / np.maximum(np.abs(fb), np.finfo(np.float64).tiny)
            both_nan = np.isnan(fa) & np.isnan(fb)
            diff[both_nan] = 0.0
            rel[both_nan] = 0.0
            max_abs = float(np.max(diff)) if diff.size else 0.0
            max_rel = float(np.max(rel)) if rel.size else 0.0
            if exact:
                ok = xa.dtype == xb.dtype and np.array_equal(xa, xb, equal_nan=True)
                note = "" if ok else ("dtype differs" if xa.dtype != xb.dtype else "not identical")
            else:
                ok = bool(np.all(np.isclose(fa, fb, rtol=rtol, atol=atol, equal_nan=True)))
                note = ""
            out.append(FieldDiff(name, ok, max_abs, max_rel, note))
    return out
