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
MRCP(1.8) and the minutes too. Minutes are not the axis because the points were timed with
different numbers of runs sharing the cores (``X`` below). Beside the 40k points, the same agents with the real
transitions of every trace in the guide's replay buffer (``guide.real_transitions``, the
paper's Sec. 4.3 argument; the default now: Table 1's runs, the same config hash), each a
line of one point. Cost per seed on a 2-core CPU, two runs side by side: ≈ 12 / 16–24 / 40 min at
10k / 40k / 160k (model fits ≈ 8–12 min of each).
"""
from experiments.common import QUICK, Experiment, Ref, Row

STEPS = (10_000, 40_000, 160_000)
T1 = "Table 1"
AGENTS = (
    ("MBPO(DQN)", ["explorer=none"], Ref(2.113, 0.02, 4140, 720, T1)),
    ("DQN(n=100,L=10)-Guide&Explore", ["explorer=heating", "value=bootstrap"],
     Ref(2.404, 0.017, 1800, 290, T1)),
)

REAL = " + real transitions"  # guide.real_transitions=true: every real transition in the buffer
LOAD = ("its minutes were timed with 3-4 runs on the 2 cores; seeds 3-4 "
        "of the same config, two runs side by side: MBPO(DQN) 16 min, G&E 23-24 min a seed")
STEAL = ("seeds 1-2 were timed beside a full test suite for 25 min, with the host taking ≈ 50 % of "
         "the CPU for a while (top's steal time): 67-68 min a seed against seed 0's 41.6")
SPLIT = ("seeds 1-2 were interrupted and resumed (their episodes' minutes summed), two runs side by "
         "side: 57.8-57.9 min a seed; seed 0 (also two side by side) 42.5")
FOOTNOTES = {("MBPO(DQN)", 40_000): LOAD, ("DQN(n=100,L=10)-Guide&Explore", 40_000): LOAD,
             ("MBPO(DQN)", 160_000): STEAL, ("DQN(n=100,L=10)-Guide&Explore", 160_000): SPLIT}
ROWS = tuple(
    Row(f"{name} {steps // 1000}k",
        [*overrides, f"guide.steps_per_episode={steps}", "guide.real_transitions=false"], paper=ref,
        footnote=FOOTNOTES.get((name, steps), ""))
    for name, overrides, ref in AGENTS for steps in STEPS) + tuple(
    # the paper's other lever at the default budget: a point of its own line beside 40k
    Row(f"{name}{REAL} 40k", [*overrides, "guide.real_transitions=true"], paper=ref)
    for name, overrides, ref in AGENTS)
# the figure's lines (agent) and point labels (guide budget) of each row
LINES = {f"{name} {steps // 1000}k": (name, f"{steps // 1000}k") for name, _, _ in AGENTS for steps in STEPS}
LINES.update({f"{name}{REAL} 40k": (f"{name}{REAL}", "40k") for name, _, _ in AGENTS})
# the x of each point: the guide's budget, exact. Its measured minutes per seed (on the
# points and in the table) do not compare across points timed under different loads: the
# 40k rows' seeds 0-2 took 37-46 min a seed with 3-4 runs on the 2 cores, seeds 3-4 of the
# same configs 16-24 min with two (issue #9's note)
X = {label: int(label.rsplit(" ", 1)[1][:-1]) * 1000 * (1.1 if REAL in label else 1) for label in LINES}
# (the real-transition points drawn a little right of their 40k: the same budget)

EXPERIMENT = Experiment(
    name="frontier",
    title="Guide compute frontier on Acrobot: MAR against the guide's model steps per episode",
    rows=ROWS,
    kind="frontier",
    seeds=(0, 1, 2),
    quick=QUICK,
    options={"lines": LINES, "x": X,
             "xlabel": "guide model steps per episode (one gradient step of batch 256 per 16); "
                       "points: minutes per seed"},
)
