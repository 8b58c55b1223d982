"""Running a Simulation and recording what it does, written once.

- :mod:`.schedule`: the events of a run on whole time steps (samples, snapshots, movie frames,
  the stop step) and the triggers that name them;
- :mod:`.driver`: :class:`~.driver.Driver`, the one loop: step to the next event, hand the state to
  the attached writers, check for signals (:mod:`taichi_seg.signals`, their one owner);
- :mod:`.writers`: the writers a caller attaches (HOOMD-blue style): timeseries, snapshots,
  anatomy, checkpoints, progress, observers such as the movie, and the counts of a sweep batch;
- :mod:`.session`: :func:`~.session.run_scenario` and :func:`~.session.resume_run`, a recorded run
  of a scenario in a run folder (:mod:`taichi_seg.runfolder`);
- :mod:`.summary`: :func:`~.summary.summarize` (``taichi-seg info``).

Importing this package imports no Taichi; the Simulation is built by the session.
"""
