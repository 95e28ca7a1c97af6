"""Events a run reports: slips, saturated and infeasible force allocations.

A contact **slips** when the force the fixed contact needs (the plant's
constraint multiplier, in the contact frame) leaves its friction cone; it
**separates** when that force's normal component turns negative (the finger
would have to pull).  :func:`contact_status` classifies one contact force;
:class:`SlipDetector` turns the per-step classifications into events at the
moments a contact goes from safe to unsafe.

>>> from gforce.cones import ContactCone, ContactModel
>>> cone = ContactCone(ContactModel.PLANAR_POINT_WITH_FRICTION, mu=0.5)
>>> contact_status(cone, [0.2, 1.0]), contact_status(cone, [0.8, 1.0]), \
contact_status(cone, [0.0, -0.1])
('ok', 'slip', 'separation')
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cones import ContactCone, ContactModel

__all__ = ["SlipEvent", "AllocationEvent", "SlipDetector", "contact_status"]

_POINT = (ContactModel.POINT_WITH_FRICTION, ContactModel.PLANAR_POINT_WITH_FRICTION)


def contact_status(cone: ContactCone, x: Any, tol: float = 1e-9) -> str:
    """``"separation"`` if ``f_n < -tol``, ``"slip"`` if the cone margin
    ``f_n - h(x) < -tol`` (N), else ``"ok"``; ``x`` (dim,) in the contact frame."""
    xx = np.asarray(x, dtype=float)
    if xx[cone.normal_index] < -tol:
        return "separation"
    if cone.margin(xx) < -tol:
        return "slip"
    return "ok"


@dataclass(frozen=True)
class SlipEvent:
    """Contact ``contact`` started to slip (``kind="slip"``) or separate
    (``kind="separation"``) at time ``t`` (s); ``margin`` (N) is its cone
    margin and ``force`` (dim,) the contact force (contact frame, N) then."""

    t: float
    contact: int
    kind: str
    margin: float
    force: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"t": self.t, "contact": self.contact, "kind": self.kind,
                "margin": self.margin, "force": list(self.force)}


@dataclass(frozen=True)
class AllocationEvent:
    """The controller's force allocation was infeasible at time ``t`` (s).

    ``kind`` is ``"saturated"`` (the controller's saturate policy replaced
    it and the run went on) or ``"infeasible"`` (the run stopped).
    ``certificate`` (d,) is the direction ``y`` proving infeasibility,
    ``support`` its support value and ``contacts`` the binding contacts (see
    :class:`gforce.errors.InfeasibleWrench`); ``message`` the error's text.
    """

    t: float
    kind: str
    message: str
    certificate: tuple[float, ...] | None = None
    support: float | None = None
    contacts: tuple[int, ...] = ()
    wrench: tuple[float, ...] | None = None

    @classmethod
    def from_error(cls, t: float, kind: str, err: Any) -> AllocationEvent:
        """From a :class:`gforce.errors.InfeasibleWrench` (or any error)."""
        cert = getattr(err, "certificate", None)
        w = getattr(err, "wrench", None)
        sup = getattr(err, "support", None)
        return cls(float(t), kind, str(err),
                   None if cert is None else tuple(float(c) for c in np.ravel(cert)),
                   None if sup is None else float(sup),
                   tuple(int(c) for c in getattr(err, "contacts", ()) or ()),
                   None if w is None else tuple(float(c) for c in np.ravel(w)))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"t": self.t, "kind": self.kind, "message": self.message,
                "certificate": None if self.certificate is None else list(self.certificate),
                "support": self.support, "contacts": list(self.contacts),
                "wrench": None if self.wrench is None else list(self.wrench)}


@dataclass
class SlipDetector:
    """Watches the contact forces step by step and records :class:`SlipEvent` s.

    ``cones`` one per contact, ``offsets`` (k + 1,) their slices of ``x``,
    ``tol`` (N) the tolerance of :func:`contact_status`.  ``unsafe_time`` (k,)
    accumulates how long (s) each contact spent slipping or separating.

    Point contacts with friction (the simulator's) are classified for all
    contacts at once (:meth:`margins`); other cones one by one.
    """

    cones: Sequence[ContactCone]
    offsets: np.ndarray
    tol: float = 1e-9
    events: list[SlipEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        k = len(self.cones)
        self._state = ["ok"] * k
        self._unsafe = False
        self.unsafe_time = np.zeros(k)
        dims = {c.dim for c in self.cones}
        self._dim = dims.pop() if len(dims) == 1 else 0
        self._fast = self._dim > 0 and all(c.model in _POINT for c in self.cones)
        if self._fast:
            mu = np.array([c.mu for c in self.cones], dtype=float)
            self._zero_mu = bool(np.any(mu == 0.0))
            with np.errstate(divide="ignore"):
                self._inv_mu = np.where(mu > 0, 1.0 / np.where(mu > 0, mu, 1.0), np.inf)

    def margins(self, x: np.ndarray) -> np.ndarray:
        """Cone margins ``f_n - h(x)`` (k,) N of the contact forces ``x`` (n,)."""
        if not self._fast:
            o = self.offsets
            return np.array([c.margin(x[o[i]:o[i + 1]]) for i, c in enumerate(self.cones)])
        X = x.reshape(-1, self._dim)
        t = np.abs(X[:, 0]) if self._dim == 2 else np.hypot(X[:, 0], X[:, 1])
        if not self._zero_mu:
            return X[:, -1] - t * self._inv_mu
        with np.errstate(invalid="ignore"):
            h = t * self._inv_mu
        h[t == 0.0] = 0.0                   # mu = 0 holds a purely normal force
        return X[:, -1] - h

    def observe(self, t: float, x: np.ndarray, h: float,
                margins: np.ndarray | None = None) -> list[SlipEvent]:
        """Classify the contact forces ``x`` (n,) at time ``t`` that hold for ``h`` s
        (``margins``: :meth:`margins` of ``x`` if already computed); returns the
        events that started now."""
        if self._fast and not self._unsafe:
            mg = self.margins(x) if margins is None else margins
            if float(mg.min()) >= -self.tol:
                return []                   # every contact safe, as before
        new = []
        o = self.offsets
        unsafe = False
        for i, cone in enumerate(self.cones):
            xi = x[o[i]:o[i + 1]]
            st = contact_status(cone, xi, self.tol)
            if st != "ok":
                unsafe = True
                self.unsafe_time[i] += h
                if self._state[i] != st:
                    ev = SlipEvent(float(t), i, st, float(cone.margin(xi)),
                                   tuple(float(v) for v in xi))
                    self.events.append(ev)
                    new.append(ev)
            self._state[i] = st
        self._unsafe = unsafe
        return new
