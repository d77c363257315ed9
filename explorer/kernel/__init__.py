"""The compiled (numba) walker's building blocks, one concept a module.

- :mod:`.jit`: the compilation options and the reference-count-free array view;
- :mod:`.trig`: the inlined ``sincos``;
- :mod:`.bezier`: the virtual constraint (Bezier polynomial in Taylor form, Estrin's scheme, its pieces);
- :mod:`.hermite`: cubic Hermite interpolation between recorded nodes;
- :mod:`.mechanics`: the closed-loop field of the two-link walker on its generated scalar kernels
  (:mod:`explorer.generated.two_link_walker`, whose module-level constants name every array layout);
- :mod:`.stages`: the DOP853 steps with the field inlined, and the Heun step to a close event;
- :mod:`.events`: the guard, event roots on the dense output, the work integral across the power's zeros;
- :mod:`.nodes`: the dense-output records;
- :mod:`.status`: the status codes and the failure checks;
- :mod:`.control`: the step-size control after an accepted DOP853 step (the two-link walker);
- :mod:`.step`: one single-support phase (flow and events) up to heel strike.

The n-DOF walker (three-link, five-link): :mod:`.decoupling` (Bezier outputs in a linear phase, the output
coordinates, the decoupling matrix and the feedback-linearising input, the exact output dynamics),
:mod:`.model_kernels` (the generated array-form kernels behind one dispatch on the model) and :mod:`.multi_step` (the
field, one step with its events and failures, the walk); its entry is :mod:`explorer.model_walk`.

The walk itself (many steps, many trials) is :mod:`explorer.walker`.
"""
