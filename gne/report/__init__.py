"""Reports: MAR / MRCP tables and figures over MLflow runs, and the paper artifacts' runner.

- ``python -m gne.report``       any MLflow filter -> table (Markdown/CSV) + learning curves
- ``python -m gne.report.make``  run what a paper artifact (experiments/<name>.py) is missing,
                                 then write experiments/results/<name>.md / .csv / .png

Modules, in the order the data flows:

- ``spec``       what an artifact is: ``Experiment`` of ``Row`` s (label, overrides, paper ``Ref``)
- ``plan``       compose + hash each row and seed, look the hash up: reuse / resume / rerun / new
- ``execute``    one ``gne.run`` Hydra multirun per row for the missing seeds
- ``store``      runs back from MLflow as a DataFrame; histories; fingerprints
- ``group``      ``group_runs``: runs -> table rows, pooled over seeds per config (both CLIs)
- ``collect``    a planned row's runs -> its table row (via ``group_runs``) and status
- ``aggregate``  per-seed MAR / MRCP -> mean ± 90 % CI; cell formatting
- ``table``      ``TableRow`` -> Markdown / CSV
- ``plots``      the figures (matplotlib)
- ``write``      an artifact's files: the table, then its kind's figure (``FIGURES`` registry)
- ``make``       the ``gne.report.make`` command: plan -> execute -> collect -> write
"""
