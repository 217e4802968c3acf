"""The paper's choices of model and planner, which the artifacts pin for their rows."""
from __future__ import annotations

# The model and planner options every run stored before gne.run's defaults became the levers
# was made with (now conf/env/<env>.yaml overrides the model: Acrobot model=acrobot_fast,
# Cartpole model=cartpole_fast): the paper's model of the system and
# plain random shooting. The artifacts pin them (experiments/common.py) and an
# archived run's command is re-read with them (gne.store.rehash), so neither changes a hash.
PAPER_CHOICES = {"model": "{env}", "planner": "rs"}


def paper_choices(overrides: list[str], env: str) -> list[str]:
    """``<group>=<option>`` of :data:`PAPER_CHOICES` for each group ``overrides`` do not
    choose (an override ``<group>=...`` or ``+<group>=...``), to put before them.

    Args:
        overrides: Hydra overrides, ``key=value`` each.
        env: the system's name (the model option of the same name).

    Returns:
        The pins, in :data:`PAPER_CHOICES`' order.
    """
    chosen = {o.split("=", 1)[0].lstrip("+") for o in overrides if "=" in o}
    return [f"{g}={v.format(env=env)}" for g, v in PAPER_CHOICES.items() if g not in chosen]
