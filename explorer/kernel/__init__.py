"""The compiled (numba) walker's building blocks, one concept a module.

- :mod:`.jit`: the compilation options and the reference-count-free array view;
- :mod:`.trig`: the inlined ``sincos``;
- :mod:`.bezier`: the virtual constraint (Bezier polynomial in Taylor form, Estrin's scheme, its pieces);
- :mod:`.hermite`: cubic Hermite interpolation between recorded nodes;
- :mod:`.mechanics`: the closed-loop field of the two-link walker from its generated scalar kernels
  (:mod:`explorer.generated.two_link_walker`, whose module-level constants name every array layout);

the integration step and the walks are in :mod:`explorer.walker`.
"""
