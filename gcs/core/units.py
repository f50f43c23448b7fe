"""Physical constants, each defined once (DESIGN 2)."""

from __future__ import annotations

__all__ = ["G_M_S2"]

#: Standard gravity; the world frame's gravity vector is ``[0, 0, -G_M_S2]`` (DESIGN 2).
G_M_S2 = 9.80665
