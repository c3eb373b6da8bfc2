"""The native closed loop: controller, feed-forward and RK4 plant as one generated C call.

:mod:`.symbolic_ops` traces a law's :meth:`~arm3dof.controllers.base.Controller.control` on
CasADi symbols, :mod:`.codegen` turns law and plant step into C, :mod:`.build` compiles and
caches it, and :mod:`.loop` runs a batch over the whole horizon with it (what
:func:`arm3dof.simulate.simulate` and :func:`arm3dof.simulate.simulate_cost` call).
"""

__all__: list[str] = []
