"""Algorithm 4.3: a unit ball rolled on the plane from one contact configuration
to another (thesis §4.4.2, Figs. 4.13-4.15).

Run: python examples/rolling_sphere_plan.py [OUTDIR]   (PNGs go to OUTDIR, default a temp dir)

Step 1 rolls straight to the target point on the plane, Step 2 rolls closed plane
figures (Lemma 4.1's square, the kite ABCDE) that move the contact point on the
ball to its target, Step 3 rolls two latitude loops that turn the angle of contact.
The rolling velocity is then integrated through the general contact equations
(eq. 4.18) to check that the target is reached."""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gforce.contact import ContactCoordinates  # noqa: E402
from gforce.rolling.sphere_plane import plan_sphere_on_plane  # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="gforce-"))
out.mkdir(parents=True, exist_ok=True)

p0 = ContactCoordinates([0.2, 0.3], [0.0, 0.0], 0.4)  # (u1 on the ball, u2 on the plane, psi)
pf = ContactCoordinates([-0.6, 2.0], [2.0, 1.0], -1.0)
plan = plan_sphere_on_plane(p0, pf)
print(f"{len(plan.segments)} segments, {plan.duration:.2f} s at 1 rad/s; Step 2B kite x* = "
      f"{[round(x, 4) for x in plan.x_star]}, Step 3 turns psi by {plan.delta_psi:.4f} rad")
print(f"closed-form end: {plan.predicted}")
print(f"integrated end:  {plan.final}")
print(f"distance to the target after integrating eq. 4.18: {plan.error:.2e}")
assert plan.error < 1e-6

t, plane, ball = plan.sample(2000)
steps = np.array([plan._locate(float(x))[0].step for x in t])
colours = {"1": "tab:blue", "2A": "tab:orange", "2B": "tab:green", "3": "tab:red"}

fig, ax = plt.subplots(figsize=(6, 6))
for st, col in colours.items():
    m = steps == st
    if m.any():
        ax.plot(plane[m, 0], plane[m, 1], ".", ms=1.5, color=col, label=f"step {st}")
ax.plot(*p0.u_o, "ko", label="start")
ax.plot(*pf.u_o, "k*", ms=12, label="target")
ax.set_aspect("equal")
ax.set_xlabel("u2 (m)")
ax.set_ylabel("v2 (m)")
ax.set_title("Contact path on the plane (Figs. 4.13-4.15)")
ax.legend(loc="best", fontsize=8)
fig.savefig(out / "rolling_sphere_plan_plane.png", dpi=110)

fig = plt.figure(figsize=(6, 6))
ax = fig.add_subplot(projection="3d")
uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(-np.pi / 2, np.pi / 2, 20))
ax.plot_wireframe(np.cos(vv) * np.cos(uu), np.cos(vv) * np.sin(uu), np.sin(vv), lw=0.2,
                  color="0.7")
for st, col in colours.items():
    m = steps == st
    if m.any():
        ax.plot(ball[m, 0], ball[m, 1], ball[m, 2], ".", ms=1.5, color=col, label=f"step {st}")
s0 = plan.pair.surface1.point(p0.u_f, p0.chart_f)
sf = plan.pair.surface1.point(pf.u_f, pf.chart_f)
ax.plot(*s0, "ko")
ax.plot(*sf, "k*", ms=12)
ax.set_title("Contact path on the ball (body frame)")
ax.legend(loc="upper left", fontsize=8)
fig.savefig(out / "rolling_sphere_plan_ball.png", dpi=110)
print(f"plots written to {out}")
