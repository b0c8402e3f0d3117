"""Time integration of the discrete particle model (Eq. 1) coupled to a linear medium."""
