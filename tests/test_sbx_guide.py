"""The SAC guide on SBX (``guide=sac_sbx``, gne/guides/sac_sbx.py, its JAX code in
gne/guides/sbx_jax.py): it learns, its torch copy reads as SBX's own networks do, its target
critics count SB3's interval, its checkpoint is its own (exact resume: tests/test_sac.py, over
both SAC guides), its archived runs keep their hashes, and the configs it cannot serve say so.
The toy system is tests/test_sac.py's."""
from dataclasses import fields

import numpy as np
import optax
import pytest
import torch

pytest.importorskip("sbx")

from test_sac import GRID, ToyModel, model_return, reseed, small, toy  # noqa: E402, F401

from gne.config import ConfigError, compose, config_hash  # noqa: E402
from gne.guides.sac import SACConfig, SACGuide  # noqa: E402
from gne.guides.sac_sbx import SBXSACConfig, SBXSACGuide  # noqa: E402
from gne.guides.sbx_jax import SBXSAC  # noqa: E402
from gne.runners.model_free import ModelFreeRunner  # noqa: E402
from gne.systems import make_system  # noqa: E402


@pytest.fixture(scope="module")
def learned(toy):  # noqa: F811 (the fixture imported above)
    system, traces = toy
    reseed(0)
    guide = SBXSACGuide(small(SBXSACConfig, steps_per_episode=2400), system, seed=0)
    stats = guide.learn(ToyModel(), traces)
    return guide, stats


def test_sbx_guide_learns_the_toy_on_the_model(learned):
    guide, stats = learned
    assert isinstance(guide.agent, SBXSAC)
    assert stats["guide_model_steps"] >= 2400 and stats["guide_gradient_steps"] > 0
    assert stats["guide_real_transitions"] >= 120 and 0 < stats["guide_ent_coef"] < 1
    a = guide.act(GRID)
    assert torch.all(torch.sign(a[:, 0]) == -torch.sign(GRID[:, 0])), a[:, 0]
    starts = torch.linspace(-1, 1, 41)[:, None]
    assert model_return(guide, starts) > -starts.abs().mean().item() + 0.1


def test_the_torch_copy_reads_as_sbx(learned):
    guide, _ = learned
    obs = torch.rand(33, 1) * 2 - 1
    a, d, v = guide.act(obs), guide.dist(obs), guide.value(obs)
    sbx_a, _ = guide.agent.predict(obs.numpy(), deterministic=True)  # SBX's own μ(s), in the Box
    assert np.abs(a.numpy() - sbx_a).max() < 1e-5
    assert torch.equal(d.mean, a) and torch.all(d.stddev > 0)
    qf = guide.agent.policy.qf_state
    squashed = torch.tanh(guide._mean(obs)).detach().numpy()
    q = np.asarray(qf.apply_fn(qf.params, obs.numpy(), squashed))  # [critics, n, 1]
    assert np.abs(q.min(axis=0)[:, 0] - v.numpy()).max() < 1e-5


def test_target_critics_take_sb3s_number_of_polyak_steps(learned):
    """⌈gradient_steps / target_update_interval⌉ steps of tau a call, at its end."""
    agent = learned[0].agent
    agent.target_update_interval = 2
    before = agent.policy.qf_state.target_params
    agent.train(gradient_steps=5, batch_size=16)
    qf = agent.policy.qf_state
    expect = before
    for _ in range(3):
        expect = optax.incremental_update(qf.params, expect, agent.tau)
    diff = [float(np.abs(np.asarray(x) - np.asarray(y)).max()) for x, y in
            zip(jax_leaves(qf.target_params), jax_leaves(expect), strict=True)]
    assert max(diff) == 0.0
    assert max(float(np.abs(np.asarray(x) - np.asarray(y)).max()) for x, y in
               zip(jax_leaves(qf.target_params), jax_leaves(before), strict=True)) > 0


def jax_leaves(tree):
    import jax
    return jax.tree_util.tree_leaves(tree)


def test_a_checkpoint_is_its_own(learned, toy):  # noqa: F811 (the fixture imported above)
    """Exact resume is tests/test_sac.py's, over both SAC guides."""
    state = learned[0].state_dict()
    assert "sbx" in state and "sb3" not in state and state["buffer"] is not None
    with pytest.raises(ConfigError, match="not trained by guide=sac "):
        SACGuide(small(), toy[0], seed=0).load_state_dict(state)
    with pytest.raises(ConfigError, match="not trained by guide=sac_sbx"):
        SBXSACGuide(small(SBXSACConfig), toy[0], seed=0).load_state_dict({"sb3": b"", "buffer": None})


@pytest.mark.parametrize("over, key", [
    (dict(backend="jax"), r"guide.kind and guide.backend of guide=sac_sbx are its hash's \(sac, sbx\)"),
    (dict(kind="sac_sbx"), "guide=sac is LeanSAC's SAC"),
    (dict(xla_threads=-1), "guide.xla_threads must be >= 0"),
])
def test_config_errors_name_the_key(over, key):
    with pytest.raises(ConfigError, match=key):
        SBXSACConfig(**over).check()


def test_the_sbx_knobs_are_its_own():
    # a knob of the other SAC guide is no knob of this one (Hydra refuses it by name)
    for guide, knob in (("sac", "guide.xla_threads=1"), ("sac", "guide.backend=sbx"),
                        ("sac_sbx", "guide.fused_adam=true")):
        with pytest.raises(Exception, match=knob.split("=")[0].split(".")[1]):
            compose("env=cartpole", f"guide={guide}", knob)


def test_the_model_free_runner_refuses_sbx():
    cfg = compose("env=cartpole", "guide=sac_sbx", "runner=model_free")
    with pytest.raises(ConfigError, match="guide=sac_sbx is a Dyna guide only"):
        ModelFreeRunner(cfg, make_system(cfg.env, cfg.budget.T))


# the archived runs of guide=sac_sbx (experiments/levers.py), seed 0: (overrides, config hash)
ARCHIVED = [
    (("explorer=heating", "value=bootstrap"), "81a35ad0df51e294"),
    (("explorer=heating", "value=bootstrap", "model.fast_tanh=true"), "7d09e78614383d7d"),
    (("explorer=heating", "value=bootstrap", "guide.xla_threads=0"), "53f5ab187ea2f2e8"),
    (("explorer=none",), "357c1c2faa58e8af"),
]


@pytest.mark.parametrize("overrides, chash", ARCHIVED)
def test_the_archived_runs_keep_their_hashes(overrides, chash):
    # the commands as the archive's rehash composes them: the paper's choices of the groups
    # the command left to the defaults (gne.pins), so conf/env's later defaults do not count
    from gne.pins import paper_choices

    words = ["env=cartpole", "guide=sac_sbx", *overrides]
    assert config_hash(compose(*paper_choices(words, "cartpole"), *words)) == chash


def test_the_preset_has_the_default_guides_knobs():
    sbx, sb3 = compose("env=cartpole", "guide=sac_sbx").guide, compose("env=cartpole", "guide=sac").guide
    assert isinstance(sbx, SBXSACConfig) and (sbx.kind, sbx.backend, sbx.xla_threads) == ("sac", "sbx", 1)
    shared = [f.name for f in fields(SBXSACConfig) if f.name in {g.name for g in fields(SACConfig)}]
    assert [getattr(sbx, k) for k in shared] == [getattr(sb3, k) for k in shared]


def test_a_served_actor_on_sbx_requires_it():
    from types import SimpleNamespace

    from gne.serve.actor_model import _requirements
    names = [r.split("==")[0] for r in _requirements(SimpleNamespace(guide=SBXSACConfig()))]
    assert {"sbx-rl", "jax", "torch", "stable-baselines3"} <= set(names)
    assert "sbx-rl" not in [r.split("==")[0] for r in _requirements(SimpleNamespace(guide=SACConfig()))]


POOL_PROBE = """
import json, os, sys
from gne.guides import sbx_jax
import jax, jax.numpy as jnp
sbx_jax.start_xla(int(sys.argv[1]))
jax.jit(lambda a: a @ a)(jnp.ones((64, 64))).block_until_ready()
pool, widths = 0, set()
for t in os.listdir("/proc/self/task"):
    stat = open(f"/proc/self/task/{t}/stat").read()
    pool += stat[stat.index("(") + 1:stat.rindex(")")] == "tf_XLAEigen"
    widths.add(len(os.sched_getaffinity(int(t))))
try:
    sbx_jax.start_xla(int(sys.argv[1]) + 1)
    again = "accepted"
except Exception as err:
    again = type(err).__name__
print(json.dumps({"pool": pool, "widths": sorted(widths), "again": again}))
"""


@pytest.mark.skipif(not hasattr(__import__("os"), "sched_setaffinity"), reason="Linux affinity")
@pytest.mark.parametrize("threads", [1, 0])
def test_xla_threads_sizes_xlas_pool_and_gives_the_cpus_back(threads):
    """XLA's flags do not bound its pool (one thread per CPU): guide.xla_threads does, and
    every thread keeps the process's CPUs; a second size in one process is refused."""
    import json
    import os
    import subprocess
    import sys

    cpus = len(os.sched_getaffinity(0))
    if threads == 0 and cpus < 2:
        pytest.skip("one CPU: XLA's own pool is one thread too")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", POOL_PROBE, str(threads)], capture_output=True,
                         text=True, env=env, check=True, timeout=300).stdout
    got = json.loads(out.strip().splitlines()[-1])
    assert got == {"pool": threads or cpus, "widths": [cpus], "again": "ConfigError"}
