"""What a reference trajectory hands to its consumers (controller, replanner, log, browser)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class FlatState:
    """The flat output and its first three time derivatives at one instant, ENU.

    A leg's boundary condition (paper Sec. IV-A: position, velocity, acceleration and
    jerk at its ends) and the state a replan starts from (Sec. IV-B).
    """

    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    a_enu_m_s2: np.ndarray
    j_enu_m_s3: np.ndarray


@dataclass(frozen=True)
class ReferenceSample:
    """Flat output and its derivatives at time(s) ``t_s`` in the world frame (ENU).

    Arrays are shape (3,) for one time or (N, 3) for N times; ``t_s`` matches.
    """

    t_s: float | np.ndarray
    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    a_enu_m_s2: np.ndarray
    j_enu_m_s3: np.ndarray

    def flat_state(self) -> FlatState:
        """This (single-time) sample as a boundary state."""
        return FlatState(self.p_enu_m, self.v_enu_m_s, self.a_enu_m_s2, self.j_enu_m_s3)


@runtime_checkable
class Reference(Protocol):
    """A trajectory the controller can follow: flat outputs at any time.

    ``speed_m_s`` is the constant speed of the arc-length parameterisation (paper
    Sec. III-D): ``x_r(t) = x_r(s = speed * t)``, so derivatives with respect to arc
    length are ``v / speed``, ``a / speed**2``, ``j / speed**3``.
    """

    @property
    def speed_m_s(self) -> float: ...

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample: ...
