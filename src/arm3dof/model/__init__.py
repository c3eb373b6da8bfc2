"""The arm's equations of motion: batched Pinocchio dynamics, the plant the simulator
integrates (and how it may differ from the controller's model), the thesis's closed forms
and kinematics that cross-check Pinocchio, and the same dynamics on CasADi symbols (for the
native closed loop)."""

__all__: list[str] = []
