"""Ground station for small fixed-wing aircraft.

Bernstein-polynomial trajectory planning (OSQP), differential-flatness control for
coordinated flight, JSBSim and PX4 (MAVLink) vehicles, and a browser ground station.
"""

__version__ = "0.1.0"
