"""Published experiments that validation runs are compared with.

Martin & Moyce 1952, "An experimental study of the collapse of liquid columns on a rigid
horizontal plane", Phil. Trans. R. Soc. A 244, 312-324 (doi:10.1098/rsta.1952.0007),
figure 3: the surge front of a collapsing 2:1 column (n^2 = 2), as Z = x / a against
T = t sqrt(2 g / a) (a: column width, x: front distance from the back wall). The points are
the digitisation of that figure distributed with PySPH (pysph/examples/db_exp_data.py,
BSD licence), for the two column sizes of the paper.
"""

from __future__ import annotations

import numpy as np

# (T, Z) for a = 2.25 in and a = 1.125 in; only Z <= 4 is kept (the validation tank is 4a
# wide, so its front stops at the far wall)
MARTIN_MOYCE_1952 = {
    "a = 2.25 in": np.array([[0.832, 1.217], [1.219, 1.474], [1.997, 2.292],
                             [2.547, 2.995]]),
    "a = 1.125 in": np.array([[0.849, 1.245], [1.212, 1.443], [1.602, 1.884],
                              [2.283, 2.689], [2.950, 3.728]]),
}


def surge_front_vs_martin_moyce(t: np.ndarray, front: np.ndarray, a: float,
                                g: float) -> dict[str, np.ndarray]:
    """Z_run(T) - Z_experiment at each experimental T, per series: the run's front
    (surge_front observable, m from the back wall) interpolated to the experiment's times."""
    big_t = np.asarray(t, np.float64) * np.sqrt(2.0 * g / a)
    z = np.asarray(front, np.float64) / a
    out = {}
    for name, pts in MARTIN_MOYCE_1952.items():
        inside = pts[:, 0] <= big_t[-1]
        out[name] = np.interp(pts[inside, 0], big_t, z) - pts[inside, 1]
    return out
