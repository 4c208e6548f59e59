"""Numerical solvers of a prepared design NLP: IPOPT, the reduced-space path and their parts."""
