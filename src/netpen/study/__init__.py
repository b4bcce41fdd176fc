"""Studies built on the simulator, in two halves.

The fixed reproduction of the thesis's chapter 10 (``netpen reproduce``): scenarios
built in code, run one after another in this process, no study file.

- :mod:`netpen.study.reproduce` -- the experiments, their figures and the summary
  against the thesis's values.
- :mod:`netpen.study.response` -- step- and tracking-response figures of merit (rise
  and settling time, overshoot, input activity) for its controller comparison.

The many-run drivers, configured by a study file or options and run in parallel on one
shared executor (a process pool, Dask or Ray):

- :mod:`netpen.study.executor` -- the executor: maps a function over jobs on the
  ``"process"``, ``"dask"`` or ``"ray"`` engine and yields results as they finish.
- :mod:`netpen.study.campaign` -- ``netpen sweep``: grid x random draws x seeds, one
  Parquet row per run, resumable.
- :mod:`netpen.study.envelope` -- ``netpen envelope``: the operability envelope, a
  bisection on the current speed per direction and sea state.
- :mod:`netpen.study.tune` -- ``netpen tune``: gain tuning with Optuna in parallel
  batches of trials.
- :mod:`netpen.study.robustness` -- tables a robustness campaign's results
  (``python -m netpen.study.robustness DIR``).

The hole detector's evaluation on rendered frames with a known answer (``netpen detect
--evaluate``): :mod:`netpen.study.detector_evaluation`.

Importing this package imports none of them.
"""
