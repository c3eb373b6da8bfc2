"""The native closed loop: controller, feed-forward and RK4 plant as one generated C call.

:mod:`.symbolic_ops` traces a law's :meth:`~arm3dof.controllers.base.Controller.control` on
CasADi symbols, :mod:`.codegen` turns law and plant step into C (separate parts: the law's C
stands alone), :mod:`.interface` declares the one struct Python and C exchange (C and ctypes
from one description), :mod:`.build` compiles and caches it under the hash of its source
(:mod:`.cache`: where, and whether that place can be trusted with code; :mod:`.memo`: the
hash of the source a warm process finds without tracing; :mod:`.probe`: the first sample
a trace or a cached library is checked at against NumPy), and :mod:`.loop`
runs a batch over the whole horizon with it (what the native backend of
:func:`arm3dof.simulate.simulate` and :func:`arm3dof.simulate.simulate_cost` calls).
"""

__all__: list[str] = []
