"""Paper artifacts as sets of runs: one module per table/figure, each with EXPERIMENT.

``python -m gne.report.make <name>`` runs what is missing from the MLflow store and writes
``experiments/results/<name>.md`` / ``.csv`` (figures: ``.png``). See docs/report.md.
"""
