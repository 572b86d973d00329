"""cell_campaign: the application. A campaign runs on the brought-up cell and is studied after.

- ``campaign``: ``cell run``: the graph, the recorder, the procedure, the run folder;
- ``run_records``: a run's hole records and truths as its bag holds them (one reader, for the
  report and for redecide);
- ``report``: holes.csv, summary.json, the figures and report.html (split by role);
- ``redecide``: the procedure offline on a recorded campaign: replay, sweep, plots, the verb;
- ``process_study``: the simulated process in one process, for the calibration test and benches;
- ``cli``: the ``cell`` command, assembling the verbs of the packages that own them.
"""
