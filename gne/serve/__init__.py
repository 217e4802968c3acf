"""The deployed actor: decisions with a deadline (:mod:`~gne.serve.decide`), the actor as
an MLflow pyfunc model (:mod:`~gne.serve.actor_model`), served by :mod:`~gne.serve.http`
(MLflow's model and protocol, every request checked by :mod:`~gne.serve.requests` first)."""
