"""Reports: MAR / MRCP tables and figures over MLflow runs, and the paper artifacts' runner.

- ``python -m gne.report``       any MLflow filter -> table (Markdown/CSV) + learning curves
- ``python -m gne.report.make``  run what a paper artifact (experiments/<name>.py) is missing,
                                 then write experiments/results/<name>.md / .csv / .png
"""
