"""The SAC guide on SBX (``guide.backend=sbx``, gne/guides/sbx_sac.py): it learns, its torch
copy reads as SBX's own networks do, its target critics count SB3's interval, its checkpoint
names it (exact resume: tests/test_sac.py, over both backends), and the configs it cannot
serve say so. The toy system is tests/test_sac.py's."""
import numpy as np
import optax
import pytest
import torch

pytest.importorskip("sbx")

from test_sac import GRID, ToyModel, model_return, reseed, small, toy  # noqa: E402, F401

from gne.config import ConfigError, compose  # noqa: E402
from gne.guides.sac import SACConfig, SACGuide  # noqa: E402
from gne.guides.sbx_sac import SBXSAC  # noqa: E402
from gne.runners.model_free import ModelFreeRunner  # noqa: E402
from gne.systems import make_system  # noqa: E402


@pytest.fixture(scope="module")
def learned(toy):  # noqa: F811 (the fixture imported above)
    system, traces = toy
    reseed(0)
    guide = SACGuide(small(steps_per_episode=2400, backend="sbx"), system, seed=0)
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


def test_a_checkpoint_names_its_backend(learned, toy):  # noqa: F811 (the fixture imported above)
    """Exact resume is tests/test_sac.py's, over both backends."""
    state = learned[0].state_dict()
    assert state["backend"] == "sbx" and state["buffer"] is not None
    with pytest.raises(ConfigError, match="trained by guide.backend=sbx, not sb3"):
        SACGuide(small(), toy[0], seed=0).load_state_dict(state)


@pytest.mark.parametrize("over, key", [
    (dict(backend="jax"), "guide.backend must be 'sb3' or 'sbx', got 'jax'"),
    (dict(backend="sbx", fused_adam=True), "guide.fused_adam is LeanSAC's"),
])
def test_config_errors_name_the_key(over, key):
    with pytest.raises(ConfigError, match=key):
        SACConfig(**over).check()


def test_the_model_free_runner_refuses_sbx():
    cfg = compose("env=cartpole", "guide=sac_paper", "runner=model_free", "guide.backend=sbx")
    with pytest.raises(ConfigError, match="guide.backend=sbx is the Dyna guide's only"):
        ModelFreeRunner(cfg, make_system(cfg.env, cfg.budget.T))


def test_the_backend_keeps_sb3_hashes_and_changes_its_own():
    from gne.config import config_hash
    base = ["env=cartpole", "guide=sac", "explorer=heating", "value=bootstrap"]
    assert config_hash(compose(*base)) == config_hash(compose(*base, "guide.backend=sb3"))
    assert config_hash(compose(*base)) != config_hash(compose(*base, "guide.backend=sbx"))


def test_the_preset_is_the_default_guide_on_sbx():
    from gne.config import config_hash
    preset = compose("env=cartpole", "guide=sac_sbx")
    assert preset.guide.backend == "sbx"
    assert config_hash(preset) == config_hash(compose("env=cartpole", "guide=sac", "guide.backend=sbx"))


def test_a_served_actor_on_sbx_requires_it():
    from types import SimpleNamespace

    from gne.serve.actor_model import _requirements
    names = [r.split("==")[0] for r in _requirements(SimpleNamespace(guide=SACConfig(backend="sbx")))]
    assert {"sbx-rl", "jax", "torch", "stable-baselines3"} <= set(names)
    assert "sbx-rl" not in [r.split("==")[0] for r in _requirements(SimpleNamespace(guide=SACConfig()))]


POOL_PROBE = """
import json, os, sys
from gne.guides import sbx_sac
import jax, jax.numpy as jnp
sbx_sac.start_xla(int(sys.argv[1]))
jax.jit(lambda a: a @ a)(jnp.ones((64, 64))).block_until_ready()
pool, widths = 0, set()
for t in os.listdir("/proc/self/task"):
    stat = open(f"/proc/self/task/{t}/stat").read()
    pool += stat[stat.index("(") + 1:stat.rindex(")")] == "tf_XLAEigen"
    widths.add(len(os.sched_getaffinity(int(t))))
try:
    sbx_sac.start_xla(int(sys.argv[1]) + 1)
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


def test_xla_threads_is_the_sbx_backends_knob():
    with pytest.raises(ConfigError, match="guide.xla_threads is XLA's"):
        compose("env=cartpole", "guide=sac", "guide.xla_threads=1")
    with pytest.raises(ConfigError, match="guide.xla_threads must be >= 0"):
        compose("env=cartpole", "guide=sac_sbx", "guide.xla_threads=-1")
    assert compose("env=cartpole", "guide=sac_sbx").guide.xla_threads == 1
