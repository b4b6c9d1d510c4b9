"""What each kernel's tank terms cost (issue 16, params.KERNEL_TERMS): the cubic and the
quintic at their defaults (level side-wall rows, artificial pressure 0.01, the lattice
pressure correction, alpha 0.2; the quintic at h = 1.3 dx), the Gaussian and poly6/spiky at
theirs (the same on the hexagonal lattice, alpha 0.5; poly6/spiky at 1.5 dx), against the
same without the artificial pressure (the only term with a per-pair cost; cubic) and against
the table's terms on the square lattice (their defaults before), Wendland's defaults beside
them, on the validation dam break at dx 0.02
(5000 particles) and a resting tank of about 2e4 particles; 1 thread, one process, the
variants interleaved, best of --repeats.

    python -m benchmarks.bench_kernel_terms [--repeats 3] [--json out.json]
"""

from __future__ import annotations

from benchmarks.bench_wcsph_defaults import SCENES, arguments, best_of_interleaved, write_report

PLAIN = [("sph.alpha", 0.1), ("sph.artificial_pressure", 0.0),
         ("sph.pressure_correction", "none"), ("sph.wall_rows", "lattice")]
VARIANTS = {
    "wendland, its defaults": [],
    "cubic, its defaults": [("sph.kernel", "cubic")],
    "cubic, its defaults without AP": [("sph.kernel", "cubic"), ("sph.artificial_pressure", 0.0)],
    "cubic, the table's terms": [("sph.kernel", "cubic")] + PLAIN,
    "quintic, its defaults (1.3 dx)": [("sph.kernel", "quintic")],
    "quintic, h = dx, the table's terms": [("sph.kernel", "quintic"), ("sph.h_factor", 1.0)] + PLAIN,
    "gaussian, its defaults (hexagonal)": [("sph.kernel", "gaussian")],
    "gaussian, the table's terms (square)": [("sph.kernel", "gaussian"),
                                             ("sph.lattice", "square")] + PLAIN,
    "poly6_spiky, its defaults (1.5 dx, hex.)": [("sph.kernel", "poly6_spiky")],
    "poly6_spiky, 1.3 dx, the table's terms": [("sph.kernel", "poly6_spiky"), ("sph.h_factor", 1.3),
                                               ("sph.lattice", "square")] + PLAIN,
}


def main() -> dict:
    a = arguments(__doc__.splitlines()[0])
    best = best_of_interleaved(VARIANTS, a.repeats, a.steps)
    rows = []
    for s in SCENES:
        for v in VARIANTS:
            r, w = best[(s, v)]
            rows.append({"scene": s, "variant": v, "particle_steps_per_s": r,
                         "wall_per_simulated_s": w})
            print(f"{s:<20} {v:<42} {r:>17.3e} {w:>15.1f}")
        ap_on = best[(s, "cubic, its defaults")][0]
        ap_off = best[(s, "cubic, its defaults without AP")][0]
        print(f"{s}: the artificial pressure's rate factor (cubic) {ap_off / ap_on:.3f}")
        rows.append({"scene": s, "artificial_pressure_factor": ap_off / ap_on})
    return write_report(a, rows)


if __name__ == "__main__":
    main()
