"""Differential-flatness control for coordinated flight (paper Sec. III)."""
