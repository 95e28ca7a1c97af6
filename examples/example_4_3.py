"""Example 4.3 / Fig. 4.7 of the thesis: mu_t, mu_w and PM against theta_11.

The planar peg-in-hole task (Sigma = diag(4, 5, 2), Delta = diag(0.8, 0.7, 0.02)) with the
two-finger hand of Fig. 4.6, built from its finger chains with the closure constraint
solved (:func:`gforce.models.two_finger_planar`), not from the printed matrices.  Grasp
planning (Algorithm 4.1) finds the optimum at theta_11 = 0.47 rad (the thesis: 0.475 rad,
27 deg).  The certified cone-aware mu_w (mu = 0.5) is drawn as a band.

Run: ``python examples/example_4_3.py [output.png]`` (default ``example_4_3.png``).
"""

from __future__ import annotations

import sys

import numpy as np

from gforce.models import two_finger_planar
from gforce.planning import plan_grasp
from gforce.quality import mu_w, planar_peg_in_hole


def main(out: str = "example_4_3.png") -> None:
    hand = two_finger_planar(mu=0.5)
    wrench, twist = planar_peg_in_hole()

    def family(q: np.ndarray):
        return hand.grasp_at(float(q[0]))

    plan = plan_grasp(family, (0.05, 1.5), wrench, twist, gamma=0.5, n_sweep=146)
    plan_t = plan_grasp(family, (0.05, 1.5), wrench, twist, gamma=0.5, objective="mu_t",
                        n_sweep=146)
    sw = plan.sweep
    th = sw.params[:, 0]
    sub = th[::9]
    brackets = [mu_w(hand.grasp_at(t), wrench, with_cones=True, rtol=1e-3) for t in sub]
    print(f"argmax mu_t = {plan_t.optimum[0]:.4f} rad, argmax PM (gamma = 0.5) = "
          f"{plan.optimum[0]:.4f} rad ({np.degrees(plan.optimum[0]):.1f} deg); thesis 0.475")
    print(f"at the optimum: mu_t = {plan.mu_t:.4f}, mu_w = {plan.mu_w:.4f} (eq. 4.13), "
          f"PM = {plan.pm:.4f}")
    b = mu_w(plan.grasp, wrench, with_cones=True, rtol=1e-3)
    print(f"certified mu_w with the friction cones (mu = 0.5): [{b.lower:.4f}, {b.upper:.4f}]")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(th, sw.mu_t, label=r"$\mu_t$ (eq. 4.12)")
    ax.plot(th, sw.mu_w, label=r"$\mu_w$ (eq. 4.13, $K = R^n$)")
    ax.plot(th, sw.pm, label=r"PM, $\gamma = 0.5$ (eq. 4.15)")
    ax.fill_between(sub, [r.lower for r in brackets], [r.upper for r in brackets],
                    color="0.6", alpha=0.6, label=r"$\mu_w$ with cones, $\mu = 0.5$ (certified)")
    ax.axvline(plan.optimum[0], color="k", ls=":", lw=1)
    ax.annotate(f"{plan.optimum[0]:.3f} rad", (plan.optimum[0], plan.pm),
                xytext=(10, 10), textcoords="offset points")
    ax.set_xlabel(r"$\theta_{11}$ (rad)")
    ax.set_ylabel("quality")
    ax.set_title("Example 4.3 / Fig. 4.7: planar peg-in-hole")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
