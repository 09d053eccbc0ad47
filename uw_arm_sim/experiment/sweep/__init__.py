"""Parameter sweeps of the closed loop: a grid or a seeded Monte Carlo, run in batches.

``spec``: what to run (:class:`~uw_arm_sim.experiment.sweep.spec.SweepSpec`, from a YAML
file or flags) and each point made a scenario; ``parameters``: what a sweep may vary;
``run``: the points cut into batches and run on a scheduler (this process, or
dask.distributed); ``report``: the table, the plots and the summary. The verb is
``uwarm sweep`` (``uw_arm_sim.cli``). May import what ``uw_arm_sim.experiment`` may.
"""
