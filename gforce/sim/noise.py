"""Measurement noise: what the controller sees instead of the true state.

:class:`MeasurementNoise` adds zero-mean Gaussian noise with the given
standard deviations to each measured quantity; the pose is perturbed on
SE(3), ``g_meas = g exp((dp, dr))`` (a body-frame perturbation), so it stays a
rigid motion.  Reproducible through ``seed``.

>>> import numpy as np
>>> from gforce.control.state import HandObjectState
>>> s = HandObjectState(np.zeros(2), np.zeros(2), np.eye(4), np.zeros(6))
>>> noisy = MeasurementNoise(q=1e-3, seed=1).sample(s)
>>> bool(np.all(noisy.q != 0.0)), bool(np.all(noisy.dq == 0.0))
(True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import lie
from ..errors import ValidationError
from .integrator import embed_twist

__all__ = ["MeasurementNoise"]


@dataclass
class MeasurementNoise:
    """Standard deviations of the measurement noise (SI units).

    ``q`` rad, ``dq`` rad/s, ``position`` m, ``rotation`` rad, ``twist``
    (m/s and rad/s, all components), ``forces`` N (the measured contact
    forces, when the simulator passes them).  ``seed`` fixes the generator.
    """

    q: float = 0.0
    dq: float = 0.0
    position: float = 0.0
    rotation: float = 0.0
    twist: float = 0.0
    forces: float = 0.0
    seed: int | None = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("q", "dq", "position", "rotation", "twist", "forces"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValidationError(name, f"noise standard deviation must be finite and "
                                      f">= 0, got {v}", value=v)
        self._rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        """Restart the generator from ``seed``."""
        self._rng = np.random.default_rng(self.seed)

    def sample(self, state: Any) -> Any:
        """A noisy copy of a :class:`~gforce.control.state.HandObjectState`."""
        rng = self._rng
        q = state.q + self.q * rng.standard_normal(state.q.shape) if self.q else state.q.copy()
        dq = state.dq + self.dq * rng.standard_normal(state.dq.shape) if self.dq \
            else state.dq.copy()
        V = state.twist + self.twist * rng.standard_normal(state.twist.shape) if self.twist \
            else state.twist.copy()
        g = state.pose.copy()
        if self.position or self.rotation:
            planar = state.twist.shape[0] == 3
            e = np.concatenate([self.position * rng.standard_normal(2 if planar else 3),
                                self.rotation * rng.standard_normal(1 if planar else 3)])
            g = g @ lie._exp_se3(embed_twist(e))
        f = state.contact_forces
        if f is not None:
            f = f + self.forces * rng.standard_normal(f.shape) if self.forces else f.copy()
        return replace(state, q=q, dq=dq, pose=g, twist=V, contact_forces=f)
