"""Monte-Carlo robustness sweeps: uncertain plants, every controller, on one machine or many.

A sweep simulates ``N`` samples of an uncertain plant with each controller; the
controllers keep the *nominal* model (see :mod:`arm3dof.mismatch`). Per controller it
reports the distribution of the settling time, the overshoot and the cost J (4.25), and the
failure rate.

Distributions
-------------
Sample ``i`` of a sweep with seed ``s`` draws, in this order, from its own generator
``Generator(PCG64(SeedSequence(s, spawn_key=(i,))))`` (the ``i``-th child of
``SeedSequence(s).spawn``), so its parameters depend on ``(s, i)`` only, never on the chunk
size, the executor or the order the chunks run in:

* ``payload`` ~ Uniform[0, ``payload_max``] kg (default 2 kg; the thesis arm's links are
  5 kg each), a point mass at the tool frame;
* ``mass_scale`` ~ Uniform[0.8, 1.2], one factor on every link's mass and inertia;
* ``friction_scale`` ~ LogUniform[0.5, 2] (uniform in log, so half and double the
  nominal friction are equally likely), on the viscous and Coulomb coefficients;
* ``noise_seed`` ~ Uniform{0, ..., 2³² − 1}: the seed of the scenario's disturbance noise
  (it replaces the scenario's seed). A scenario without noise (``step``) has no random
  disturbance, and the seed is recorded but changes nothing; ``disturbance`` has noise.

Metrics of a run: the step figures of :func:`arm3dof.analysis.metrics.step_info` on the reference's
final constant segment; ``settling_time`` is the latest of the joints' settling times
(NaN if a joint has not settled by the end), ``overshoot`` the largest joint overshoot
[%], ``final_error`` the largest joint error at the end ``max_j |e_j(T)|`` [rad], ``iae``
the sum over the joints [rad·s], ``cost`` J with the controller's thesis weight ``w`` (inf
if diverged), ``peak_torque`` the largest |u| [N·m]. A run *fails* if it
diverged or (for a step or set-point reference) did not settle; for a moving reference
(ramp, sine) settling does not apply and only divergence counts.

Batching different plants
-------------------------
A chunk of ``chunk_size`` consecutive samples is one task: each controller simulates the
whole chunk as one batch, the plant being a :class:`~arm3dof.mismatch.PlantBatch` (the
chunk's plant models stacked as one Pinocchio forest, bitwise equal to simulating each
sample alone), with per-sample friction inside the plant step and per-sample disturbance
torques (:class:`BatchDisturbance`). So a continuous payload draw costs no more than a
batch of identical plants, and nothing is quantised: a 10-s step run takes about 6 ms per
sample and controller in a batch of 64, against about 50 ms simulated alone (B = 1, its
own :class:`~arm3dof.dynamics.Dynamics`). Measured on the 2-core development machine, 3
controllers, 10-s step, chunks of 64: about 55 samples/s in one process, 100 samples/s on
2 worker processes, 90 samples/s on a 2-worker Dask ``LocalCluster``.

Executors and memory
--------------------
``executor="inprocess"`` runs the chunks in order in this process; ``"processes"`` on a
``ProcessPoolExecutor`` (``spawn`` context) of ``workers`` processes; ``"dask"`` on a Dask
cluster (``distributed.Client(dask_address)``, or a ``LocalCluster``/``Client`` passed
in). A task is the top-level :func:`run_chunk` (through
:func:`~arm3dof.studies.sweep.executors.checked_chunk`, which first checks that the worker's
robot has the sweep's model digest) on plain data (robot name or URDF path with its locked
joints, the scenario's table, controller names, gain tables, the sample range and the seed)
and returns plain rows, so any executor pickles it cheaply; a worker
loads the robot once and caches it. At most ``2 × workers`` tasks are in flight; each
finished chunk is written at once, atomically, to ``out_dir/chunks/chunk-NNNNN-<sum>.csv``
(``<sum>``: the first 128 bits of the SHA-256 of ``sweep.json``'s digest, a newline and the
chunk's bytes), and its rows are dropped. A sweep interrupted part-way keeps its finished
chunks; ``resume`` verifies each one (its checksum, its row count and its content: the
columns, each row's sample, controller and drawn parameters, flags and numbers; a chunk
that fails is removed, with a one-line warning saying why, and computed again) and skips
the good ones, and the final ``samples.csv`` must hold every sample.

A resume continues only what was started: ``sweep.json`` records everything the numbers
depend on (the robot's model digest, the resolved scenario, controllers and plug-in file
digests, gains, options, samples, seed, chunks, distributions, the arm3dof, NumPy and
Pinocchio versions) and its own digest (:mod:`~arm3dof.studies.sweep.config`); a file
edited by hand, a URDF or plug-in file changed since, or a call with other settings is
refused in one line naming what differs. ``resume_sweep`` and ``sweep --resume`` import a
plug-in named in ``sweep.json`` only when the user names it again or trusts the sweep's
plug-ins (:mod:`~arm3dof.studies.sweep.plugins`): a directory someone sent is data, not
code. A sweep's work is bounded before it starts
(:func:`~arm3dof.studies.sweep.plan.check_work`: RK4 steps of the whole sweep, recorded
values per chunk, each refusal with its estimate).
Results depend neither on the executor nor on the chunk size: every run of a batch is
computed independently of the others, so the same seed gives byte-identical files (a
resume still insists on the stored chunk size, which names the chunk files).

A script that uses ``executor="processes"`` must guard its entry point with
``if __name__ == "__main__":`` (the ``spawn`` context imports it in every worker). Dask
workers need arm3dof installed; a robot loaded from a URDF path needs that path on them.

At the end ``samples.csv`` is concatenated from the chunk files by streaming, and
``summary.json`` and ``boxplots.png`` are computed from one pass over them that keeps
only five float64 metric columns and two flags per controller and sample (42 bytes: about
42 MB per controller for a million samples); quantiles need those columns whole.
"""

from .chunk import run_chunk
from .draws import Distributions, Sample, draw_sample, draw_samples
from .executors import keep_freed_memory
from .files import COLUMNS, read_samples
from .plan import SweepPlan, plan_sweep
from .resume import plan_from_directory, resume_sweep, stored_config
from .run import SweepSummary, execute_sweep, run_sweep

__all__ = [
    "COLUMNS",
    "Distributions",
    "Sample",
    "SweepPlan",
    "SweepSummary",
    "draw_sample",
    "draw_samples",
    "execute_sweep",
    "keep_freed_memory",
    "plan_from_directory",
    "plan_sweep",
    "read_samples",
    "resume_sweep",
    "run_chunk",
    "run_sweep",
    "stored_config",
]
