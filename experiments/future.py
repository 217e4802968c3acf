"""The paper's future work, measured in the ablation's protocol (Acrobot DQN(n=100,L=10)-G&E,
the first 20 episodes, the capped fit; experiments/ablation.py): (c) a front-loaded guide
schedule (``guide.front_steps``, ``guide.front_episodes``) and (b) dual policy iteration
(``guide.imitate_steps``: the guide pulled towards the planner's chosen actions on the real
states, gne/guides/dual.py) and (a) value uncertainty for exploration (``guide.q_heads``:
bootstrapped Q heads, gne/guides/heads.py; ``value.kappa_v``: the bootstrap score optimistic
by their spread). Its rows are ablation.py's FUTURE: they join the ablation table
(the same runs) once their 3 seeds are archived.
"""
from experiments.ablation import FUTURE
from experiments.common import Experiment, made_with

EXPERIMENT = Experiment(
    name="future",
    title="The paper's future work in the ablation's protocol (Acrobot DQN(n=100,L=10)-G&E, "
          "first 20 episodes, capped fit): a front-loaded guide schedule, dual policy iteration, "
          "value uncertainty",
    rows=made_with(FUTURE),
    seeds=(0, 1, 2),
)
