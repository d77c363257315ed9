"""Robustness analyses of closed-loop gaits (docs/methods.md#analyses): Floquet multipliers, the reduced region of
attraction (brute force and the hybrid-zero-dynamics fast path), and the studies (terrain, speed
regulation, model uncertainty, comparison of gaits, coupling-robustness correlation)."""

__all__: list[str] = []
