"""Control-theoretic analyses of a mode's closed loop: H-infinity design and LMI certificates."""
