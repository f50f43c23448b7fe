"""Trajectory planning: Bernstein legs solved by OSQP, loiters, replanning (paper Sec. IV)."""
