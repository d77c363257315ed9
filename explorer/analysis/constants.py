"""Constants of the analyses that the command line needs without importing the compiled kernels."""

__all__ = ["PHASES", "METHODS"]

PHASES = (0, 20, 40, 60, 80, 100)  # RoA phases of docs/methods.md#region-of-attraction, percent of the nominal step
METHODS = ("fast", "brute")  # RoA: the hybrid-zero-dynamics map, or the compiled walker
