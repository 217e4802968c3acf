"""The deployed actor: decisions with a deadline (:mod:`~gne.serve.decide`) and the actor as
an MLflow pyfunc model (:mod:`~gne.serve.actor_model`), served by ``mlflow models serve``."""
