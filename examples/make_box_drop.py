"""Write examples/box_drop.xyz: ballast-sized spheres on a loose jittered lattice above the box
of examples/legacy/box.dat (0.4 x 0.4 x 0.3 m, open top). Reproducible (seed 2026).

Sizes: uniform diameters 31.5-50 mm, the range of the TB/T 2140 special grade's main
fractions (shared/reference/ballast.md 1.x).
"""
import os

import numpy as np

rng = np.random.default_rng(2026)
d_min, d_max = 0.0315, 0.050
pitch = 0.056                                   # > d_max: no initial overlaps
n_side, n_layers = 6, 8
g = np.stack(np.meshgrid(np.arange(n_side), np.arange(n_side), np.arange(n_layers),
                         indexing="ij"), -1).reshape(-1, 3)
centers = 0.04 + g * pitch + rng.uniform(-0.002, 0.002, g.shape)
centers[:, 2] += 0.0
radii = rng.uniform(d_min, d_max, len(centers)) / 2
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "box_drop.xyz")
with open(out, "w") as f:
    f.write("# x y z r [m]: 288 ballast spheres above a 0.4 x 0.4 m box (make_box_drop.py)\n")
    for c, r in zip(centers, radii):
        f.write(f"{c[0]:.6f} {c[1]:.6f} {c[2]:.6f} {r:.6f}\n")
print(out, len(radii))
