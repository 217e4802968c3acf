"""gne's agent: ``preset=agent``, the fastest G&E we measured that keeps Table 1's numbers, at the
paper's budget — Acrobot 10 seeds, Cartpole 5 — each section's first row, then Table 1's G&E
(the paper's model and plain random shooting) for comparison, with the worst seed's MAR.

``preset=agent`` (conf/preset/agent.yaml) is G&E (``explorer=heating value=bootstrap``) on
gne.run's default models (Acrobot ``model=acrobot_fast``: the fit capped after the first
fits; Cartpole ``model=cartpole_fast``: the fast tanh), plus Acrobot's compiled rollout
(``planner.compile=true``, conf/preset_env/agent_acrobot.yaml). It composes to the config
of the levers rows (experiments/levers.py), so their archived seeds are this row's first
seeds. Acrobot's third row is the agent with the guide's K = 5 bootstrapped Q heads averaged
(no optimism), the future-work idea that won the 20-episode ablation, at the paper's budget
on the ablation's 3 seeds. The rows are not pinned (experiments/common.py ``made_with``):
the preset is what a user gets.
"""
import dataclasses

from experiments.common import Experiment, Row, pinned
from experiments.table1 import table1_row

AGENT = ("preset=agent",)



def table1(label: str) -> Row:
    """Table 1's row, pinned to the paper's model and planner as Table 1 pins it."""
    row = table1_row(label)
    return dataclasses.replace(row, overrides=pinned(row))


ROWS = (
    Row("gne's agent, DQN(n=100,L=10)-G&E", list(AGENT), seeds=tuple(range(10))),
    table1("DQN(n=100,L=10)-Guide&Explore"),
    # the one future-work idea that won the 20-episode ablation (experiments/future.py)
    Row("gne's agent + K=5 Q heads (κ_V=0), DQN(n=100,L=10)-G&E", [*AGENT, "guide.q_heads=5"],
        seeds=(0, 1, 2)),
    Row("gne's agent, SAC(n=500,L=20)-G&E", list(AGENT), env="cartpole", seeds=tuple(range(5))),
    table1("SAC(n=500,L=20)-Guide&Explore"),
)

EXPERIMENT = Experiment(
    name="agent",
    title="gne's agent (preset=agent) against Table 1's G&E (MAR ↑, worst seed, MRCP ↓, CPU min a seed)",
    rows=ROWS,
    options={"worst": True},
)
