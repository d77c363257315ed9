"""Symbolic derivations (SymPy only): planar models, their dynamics, velocity decomposition,
coupling coefficients, impact map, LaTeX walkthroughs and code export."""
