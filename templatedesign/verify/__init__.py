"""Forward simulation of the full model and verification of a design by simulation."""
