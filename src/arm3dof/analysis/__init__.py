"""What a simulated run tells: step figures, the cost J, IAE, effort and chattering
(:mod:`.metrics`), and the steady-state oscillation after settling (:mod:`.oscillation`)."""
