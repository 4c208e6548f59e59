"""The design problem: constraints, settings, the NLP, the solve, its results and multi-point
designs."""
