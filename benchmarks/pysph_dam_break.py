"""Reference timing of PySPH 1.0b2's WCSPH dam break, for the comparison in docs/benchmarks.md.
Not run by `make bench` (PySPH is not a dependency). To reproduce:

    python3 -m venv /tmp/pysph-venv && /tmp/pysph-venv/bin/pip install pysph==1.0b2
    OMP_NUM_THREADS=2 /tmp/pysph-venv/bin/python benchmarks/pysph_dam_break.py \
        --openmp --dx 0.02 --tf 0.002 --disable-output -q -d /tmp/pysph_out   # compile once
    OMP_NUM_THREADS=2 /tmp/pysph-venv/bin/python benchmarks/pysph_dam_break.py \
        --openmp --dx 0.02 --tf 0.3 --disable-output -q -d /tmp/pysph_out     # timed

A wrapper around pysph.examples.dam_break_2d (1 x 2 column in a 4 x 4 tank, WendlandQuintic,
h = 1.3 dx, Tait EOS, c0 = 62.6, alpha = 0.1, continuity density, PEC integrator, CFL 0.3).

The shipped example builds particles with the module-level h, m (dx=0.03
values) whatever --dx says.  Here h = hdx*dx and m = rho0*dx^2 are reset for
the requested dx.  setup() (incl. code generation/compilation) and solve() are
timed separately; a JSON line with the measurements is printed at the end.
"""
import json
import os
import sys
import time

import numpy as np
from compyle.config import get_config
from pysph.examples import dam_break_2d as db


class FairDamBreak2D(db.DamBreak2D):
    def create_particles(self):
        fluid, boundary = super().create_particles()
        dx, hdx, rho0 = self.dx, self.hdx, db.ro
        for pa in (fluid, boundary):
            pa.h[:] = hdx * dx
            pa.m[:] = rho0 * dx * dx
        self._nf, self._nb = fluid.get_number_of_particles(), \
            boundary.get_number_of_particles()
        self._dts = []
        return [fluid, boundary]

    def post_step(self, solver):
        self._dts.append(solver.dt)


if __name__ == '__main__':
    app = FairDamBreak2D(fname='dam_break_fair')
    t0 = time.perf_counter()
    app.setup(sys.argv[1:])
    t1 = time.perf_counter()
    app.solve()
    t2 = time.perf_counter()
    s = app.solver
    dts = np.array(app._dts)
    wall = t2 - t1
    nsteps = s.count
    ntot = app._nf + app._nb
    fl = app.particles[0]
    res = dict(
        dx=app.dx, hdx=app.hdx, h=float(fl.h[0]), h_end_min=float(fl.h.min()),
        h_end_max=float(fl.h.max()), m=float(fl.m[0]), c0=app.co,
        alpha=app.scheme.scheme.alpha, kernel=type(s.kernel).__name__,
        integrator=type(s.integrator).__name__,
        openmp=get_config().use_openmp,
        omp_threads=os.environ.get('OMP_NUM_THREADS'),
        n_fluid=app._nf, n_boundary=app._nb, tf=s.tf, t_end=s.t,
        nsteps=nsteps, dt_initial_nominal=0.125 * app.h / app.co,
        dt_min=float(dts.min()), dt_max=float(dts.max()),
        dt_median=float(np.median(dts)), dt_last=float(dts[-1]),
        setup_s=t1 - t0, wall_s=wall,
        wall_per_sim_s=wall / s.t,
        pstep_per_s_all=ntot * nsteps / wall,
        pstep_per_s_fluid=app._nf * nsteps / wall,
        fluid_ymin=float(fl.y.min()), fluid_xmax=float(fl.x.max()),
        vmax=float(np.sqrt(fl.u**2 + fl.v**2).max()),
        rho_min=float(fl.rho.min()), rho_max=float(fl.rho.max()),
    )
    print('RESULT ' + json.dumps(res))
