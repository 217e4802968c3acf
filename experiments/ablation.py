"""Ablation: what each ingredient beyond the paper buys in early learning, Acrobot RSActor
and DQN-G&E.

Every row is RSActor(n=100,L=10) or DQN(n=100,L=10)-G&E over the first 20 episodes (the
part of a campaign a slow system affords, and where gne is least ahead of the paper's
pace), with one fit for all rows: the capped fit of docs/benchmarks.md (1 500 gradient
steps, warm patience 10, one lr drop), so that an ensemble of E members costs E capped fits
and the table runs on a CPU. Read down the first column: E (ensemble size, PETS TS1), then
propagation and the uncertainty score at E = 3, then the planner's aggregation (MPPI) and
iCEM's warm start on the single model; then the same ingredients under G&E (the guide
heated, bootstrap score; the guide trains on the same model, the ensemble's propagation
included), POPLIN-A's CEM refinement of G&E's proposals at the same n·L budget, and POPLIN-A on
the ensemble's mean. MAR here is the mean of episodes 11-20, MRCP(1.8) within those 20.
"""
from experiments.common import Experiment, Row, made_with

N20 = ("budget.N=20",)
FIT = ("model.max_steps=1500", "model.warm_patience=10", "model.warm_lr_drops=1")
MEMBER_FIT = tuple(f"model.member.{k}" for k in (s.removeprefix("model.") for s in FIT))


def ensemble(members: int, propagation: str = "TS1", *more: str) -> tuple[str, ...]:
    return ("model=ensemble", f"model.members={members}", f"model.propagation={propagation}",
            *MEMBER_FIT, *more)


RS = ("explorer=random", *N20)
GE = ("explorer=heating", "value=bootstrap", *N20)

ROWS = (
    Row("RSActor, DMDN (E=1)", [*RS, *FIT]),
    Row("RSActor, ensemble E=3 TS1", [*RS, *ensemble(3)]),
    Row("RSActor, ensemble E=5 TS1", [*RS, *ensemble(5)]),
    Row("RSActor, ensemble E=3 TSinf", [*RS, *ensemble(3, "TSinf")]),
    Row("RSActor, ensemble E=3 mean", [*RS, *ensemble(3, "mean")]),
    Row("RSActor, ensemble E=3 TS1, optimistic κ=1", [*RS, *ensemble(3, "TS1", "value.kappa=1")]),
    Row("RSActor, ensemble E=3 TS1, pessimistic κ=-1", [*RS, *ensemble(3, "TS1", "value.kappa=-1")]),
    # λ in score units: a 10-step Acrobot return spans ≈ 0.1 across the n rollouts, so λ = 1
    # weights them all alike; λ = 0.02 leaves an effective sample size of a few rollouts
    Row("RSActor, DMDN, MPPI λ=0.02", [*RS, *FIT, "planner.aggregate=mppi", "planner.temperature=0.02"]),
    Row("RSActor, DMDN, keep best (iCEM)", [*RS, *FIT, "planner.keep_best=true"]),
    Row("DQN-G&E, DMDN (E=1)", [*GE, *FIT]),
    Row("DQN-G&E, ensemble E=3 TS1", [*GE, *ensemble(3)]),
    Row("DQN-G&E, ensemble E=5 TS1", [*GE, *ensemble(5)]),
    Row("DQN-G&E, ensemble E=3 mean", [*GE, *ensemble(3, "mean")]),
    Row("DQN-G&E, ensemble E=3 TS1, optimistic κ=1", [*GE, *ensemble(3, "TS1", "value.kappa=1")]),
    Row("DQN-G&E, ensemble E=3 mean, optimistic κ=1", [*GE, *ensemble(3, "mean", "value.kappa=1")]),
    Row("DQN-G&E, DMDN, keep best (iCEM)", [*GE, *FIT, "planner.keep_best=true"]),
    # the same λ as RSActor's: G&E's bootstrap value adds α·V(s_L) to every score alike
    Row("DQN-G&E, DMDN, MPPI λ=0.02", [*GE, *FIT, "planner.aggregate=mppi", "planner.temperature=0.02"]),
    # POPLIN-A: half of n are G&E's proposals, then 2 CEM iterations of 25 (n·L model steps)
    Row("DQN-G&E, DMDN, POPLIN-A (i=2)", [*GE, *FIT, "planner=poplin"]),
    # the best model (the members' mean) with the best single-model planner idea
    Row("DQN-G&E, ensemble E=3 mean, POPLIN-A (i=2)", [*GE, *ensemble(3, "mean"), "planner=poplin"]),
)

# The paper's future work in this protocol, also its own artifact (experiments/future.py,
# `make future`): its rows, 3 seeds each archived, end the ablation table (the same runs).
FUTURE = (
    # (c) a front-loaded guide schedule, the compute frontier's guide
    # steps where they buy MRCP: 160k model steps in each of the first 5 trainings, 20k after
    # (1.1M in 20 episodes against the rows' 0.8M)
    Row("DQN-G&E, DMDN, front-loaded guide (160k x5, then 20k)",
        [*GE, *FIT, "guide.front_steps=160000", "guide.front_episodes=5", "guide.steps_per_episode=20000"]),
    # (b) dual policy iteration: after each episode's training, 500 steps of a large-margin
    # loss (margin 0.8 in Q's units) towards the planner's chosen actions on the real states
    Row("DQN-G&E, DMDN, dual policy iteration (500 steps, m=0.8)",
        [*GE, *FIT, "guide.imitate_steps=500", "guide.imitate_margin=0.8"]),
    # (a) value uncertainty for exploration: 5 bootstrapped Q heads (gne/guides/heads.py), the
    # guide's Q their mean, and the bootstrap score optimistic where they disagree: V(s_L) =
    # max_a Q + κ_V·σ_Q. κ_V = 10 from σ_Q's scale in seed 0's first episodes: across the n
    # rollouts σ_Q(s_L) varies ≈ 1/70 of what the scores do, so κ_V·σ_Q moves a choice by
    # ≈ 1/7 of the scores' spread (κ_V = 1 would change next to none)
    Row("DQN-G&E, DMDN, value uncertainty (K=5 heads, κ_V=10)",
        [*GE, *FIT, "guide.q_heads=5", "value.kappa_v=10"]),
    # its control: the same 5 heads, no optimism (κ_V = 0): what the heads' mean Q does alone
    Row("DQN-G&E, DMDN, K=5 Q heads, no optimism (κ_V=0)", [*GE, *FIT, "guide.q_heads=5"]),
)

EXPERIMENT = Experiment(
    name="ablation",
    title="Ablation: ensemble size, propagation, uncertainty score, planner ideas and the paper's future work "
          "(Acrobot RSActor(n=100,L=10) and DQN(n=100,L=10)-G&E, first 20 episodes, capped fit)",
    rows=made_with((*ROWS, *FUTURE)),
    seeds=(0, 1, 2),
)
