"""Nonlinear dynamics of the closed loop: Hopf points, periodic orbits and the describing function (#18)."""
