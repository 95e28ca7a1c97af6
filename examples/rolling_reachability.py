"""Which rolling pairs can reach every contact configuration (Algorithm 4.2), and
a numerically planned rolling motion of an ellipsoid on the plane.

Run: python examples/rolling_reachability.py [OUTDIR]   (PNGs go to OUTDIR, default a temp dir)

Chow's rank test at a point: rank 5 means every nearby configuration is reachable
by rolling; two balls of equal radius (Ex. 4.5, rho = 1) reach only a
2-dimensional set, and the planner refuses a target off it."""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gforce.rolling import NotReachable, RollingDisk, RollingPair  # noqa: E402
from gforce.rolling.planner import plan_rolling  # noqa: E402
from gforce.surfaces import Cylinder, Ellipsoid, Plane, Sphere  # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="gforce-"))
out.mkdir(parents=True, exist_ok=True)

p = np.array([0.3, 0.2, 0.1, -0.2, 0.5])
print("Lie algebra rank of the rolling distribution (depth 4):")
for name, system, q in [
    ("ball on plane (Ex. 4.4)", RollingPair(Sphere(1.0), Plane()), p),
    ("ball on ball, rho = 2 (Ex. 4.5)", RollingPair(Sphere(1.0), Sphere(2.0)), p),
    ("ball on ball, rho = 1 (Ex. 4.5)", RollingPair(Sphere(1.0), Sphere(1.0)), p),
    ("ellipsoid on plane", RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane()), p),
    ("ball on cylinder", RollingPair(Sphere(0.3), Cylinder(1.0)), p),
    ("disk on plane (Ex. 4.6)", RollingDisk(), p[:4]),
]:
    A = system.accessibility(q, depth=4)
    print(f"  {name:34s} rank {A.rank} of {A.dim}; smallest singular value "
          f"{A.singular_values[A.dim - 1] if A.singular_values.size >= A.dim else 0.0:.2e}")

equal = RollingPair(Sphere(1.0), Sphere(1.0))
try:
    plan_rolling(equal, p, p + [0.2, 0.1, 0.1, 0.3, 0.2], restarts=0)
except NotReachable as e:
    print(f"equal balls: refused, reachable dimension {e.reachable_dim}, "
          f"nearest reachable configuration {e.distance:.3f} away")

pair = RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane())
p0 = np.array([0.1, 0.2, 0.0, 0.0, 0.0])
pf = np.array([0.35, -0.1, 0.2, 0.15, 0.6])
plan = plan_rolling(pair, p0, pf)
print(f"ellipsoid on plane: planned in {plan.iterations} iterations, endpoint error "
      f"{plan.error:.1e}")
tr = plan.trajectory()
t = np.linspace(0.0, plan.duration, 200)
w = np.array([plan.rolling_velocity(x) for x in t])

fig, axs = plt.subplots(1, 3, figsize=(13, 4))
axs[0].plot(tr.p[:, 0], tr.p[:, 1], "-")
axs[0].plot(*p0[:2], "ko")
axs[0].plot(*pf[:2], "k*", ms=10)
axs[0].set_title("contact on the ellipsoid (chart u1)")
axs[1].plot(tr.p[:, 2], tr.p[:, 3], "-")
axs[1].plot(*p0[2:4], "ko")
axs[1].plot(*pf[2:4], "k*", ms=10)
axs[1].set_aspect("equal")
axs[1].set_title("contact on the plane (m)")
axs[2].plot(t, w[:, 0], label="w_x")
axs[2].plot(t, w[:, 1], label="w_y")
axs[2].plot(tr.t, tr.p[:, 4], label="psi")
axs[2].legend()
axs[2].set_title("rolling velocity (rad/s) and psi (rad)")
fig.tight_layout()
fig.savefig(out / "rolling_reachability.png", dpi=110)
print(f"plot written to {out}")
