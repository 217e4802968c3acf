"""Every brick's config schema, one module per group (``model``, ``guide``, ``explorer``,
``planner``, ``value``, ``actor``, ``runner``; ``system`` for ``gne.fit``), each stored in
Hydra's ConfigStore as ``<group>/base_<name>`` by its registry's ``schema(name)``.

They import no torch, MLflow, gymnasium or stable-baselines3: a config is composed and
validated from these alone (:func:`gne.config.register`), so bad input is refused before the
libraries of a run load; each implementation imports its schema from here and registers
itself for it (:mod:`gne.registry`).
"""
