"""Runners: what one (config, seed) run executes — the iterated loop, or the model-free
baseline on the real system — each registered with its schema (``gne.bricks.RUNNERS``)."""
