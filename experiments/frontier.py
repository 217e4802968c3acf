"""The compute frontier of the DQN guide (issue #9): MBPO(DQN) and DQN-G&E at several guide
budgets on Acrobot (paper protocol N=100, T=200, n=100, L=10), 3 seeds each.

The guide budget is its model steps per episode (``guide.steps_per_episode``; one gradient
step of batch 256 per 16-env VecEnv step, so 1/16 as many gradient steps): 10k, 40k (the
default's) and 160k, each with the model rollouts alone in the guide's replay buffer
(``guide.real_transitions=false``, pinned: the default before issue #9 took the real
transitions, so the 40k points are the old Table 1's runs and Table 6's "DQN" row). The figure
puts MAR (± 90 % CI) against that budget (log axis), one line per agent, the paper's MAR as
dashed lines, each point annotated with the median wall minutes of its seeds at threads=1
(the whole run: model fits, guide, decisions; its episodes summed); the table beside it has
MRCP(1.8) and the minutes too. Wall minutes are not the axis because the points were timed
with different numbers of runs sharing the cores (``X`` below); a second panel puts MAR against
the median CPU minutes of a seed, the process's own, which other runs on the cores inflate
far less. Beside the 40k points, the same agents with the real
transitions of every trace in the guide's replay buffer (``guide.real_transitions``, the
paper's Sec. 4.3 argument; the default now: Table 1's runs, the same config hash), each a
line of one point. Cost of a seed on a 2-core CPU, in CPU minutes: ≈ 15–17 at 10k, ≈ 21–24 at
40k (the table's CPU min/seed gives each row's median, 160k's too).
"""
from experiments.common import QUICK, Experiment, Ref, Row, made_with

STEPS = (10_000, 40_000, 160_000)
T1 = "Table 1"
AGENTS = (
    ("MBPO(DQN)", ["explorer=none"], Ref(2.113, 0.02, 4140, 720, T1)),
    ("DQN(n=100,L=10)-Guide&Explore", ["explorer=heating", "value=bootstrap"],
     Ref(2.404, 0.017, 1800, 290, T1)),
)

REAL = " + real transitions"  # guide.real_transitions=true: every real transition in the buffer
ROWS = tuple(
    Row(f"{name} {steps // 1000}k",
        [*overrides, f"guide.steps_per_episode={steps}", "guide.real_transitions=false"], paper=ref)
    for name, overrides, ref in AGENTS for steps in STEPS) + tuple(
    # the paper's other lever at the default budget: a point of its own line beside 40k
    Row(f"{name}{REAL} 40k", [*overrides, "guide.real_transitions=true"], paper=ref)
    for name, overrides, ref in AGENTS)
# the figure's lines (agent) and point labels (guide budget) of each row
LINES = {f"{name} {steps // 1000}k": (name, f"{steps // 1000}k") for name, _, _ in AGENTS for steps in STEPS}
LINES.update({f"{name}{REAL} 40k": (f"{name}{REAL}", "40k") for name, _, _ in AGENTS})
# the x of each point: the guide's budget, exact. Its measured wall minutes per seed (on
# the points and in the table) do not compare across points timed under different loads;
# the CPU minutes (the second panel, the table's CPU min/seed) compare better
X = {label: int(label.rsplit(" ", 1)[1][:-1]) * 1000 * (1.1 if REAL in label else 1) for label in LINES}
# (the real-transition points drawn a little right of their 40k: the same budget)

EXPERIMENT = Experiment(
    name="frontier",
    title="Guide compute frontier on Acrobot: MAR against the guide's model steps per episode",
    rows=made_with(ROWS),
    kind="frontier",
    seeds=(0, 1, 2),
    quick=QUICK,
    options={"lines": LINES, "x": X,
             "xlabel": "guide model steps per episode (one gradient step of batch 256 per 16);\n"
                       "points: wall minutes per seed"},
)
