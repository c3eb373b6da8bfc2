"""The arm's equations of motion: batched Pinocchio dynamics, the plant the simulator
integrates (and how it may differ from the controller's model), the cross-check of a
Pinocchio model (structural identities, and a preset's closed forms where it has them), and
the same dynamics on CasADi symbols (for the native closed loop)."""

__all__: list[str] = []
