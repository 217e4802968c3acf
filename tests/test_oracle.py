"""model=oracle: the systems' batched true dynamics against the real envs, and OracleModel."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "disable")

from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from gne.bricks import MODELS
from gne.config import ConfigError, EnvConfig
from gne.models.oracle import OracleConfig, OracleModel
from gne.systems import acrobot, cartpole, load_callable, make_system
from gne.systems.cartpole import CartpoleSwingupEnv, MujocoDynamics

CONF = Path(__file__).resolve().parents[1] / "conf"


def _env_cfg(name: str) -> EnvConfig:
    fields = OmegaConf.to_container(OmegaConf.load(CONF / "env" / f"{name}.yaml"))
    fields.pop("defaults", None)  # the env's choice of other groups' options (Hydra's)
    return EnvConfig(**fields)


# -- Acrobot: gymnasium's equations ----------------------------------------------------------


def _acrobot_states(rng, B):
    """Random states over the whole state space, velocities up to their clipping bounds."""
    return np.stack([rng.uniform(-np.pi, np.pi, B), rng.uniform(-np.pi, np.pi, B),
                     rng.uniform(-4 * np.pi, 4 * np.pi, B), rng.uniform(-9 * np.pi, 9 * np.pi, B)], 1)


def _acrobot_obs(S):
    return np.stack([np.cos(S[:, 0]), np.sin(S[:, 0]), np.cos(S[:, 1]), np.sin(S[:, 1]),
                     S[:, 2], S[:, 3]], 1)


@pytest.fixture(scope="module")
def acro():
    env = gym.make("Acrobot-v1").unwrapped
    env.reset(seed=0)
    return env


def test_acrobot_matches_gymnasium_step_float32(acro):
    """The env's own float32 observations in, its float32 observations out, to 1e-5."""
    rng = np.random.default_rng(0)
    B = 600
    obs = _acrobot_obs(_acrobot_states(rng, B)).astype(np.float32)
    acts = rng.integers(0, 3, B)
    o64 = obs.astype(np.float64)
    # the float64 state this float32 observation stands for
    S = np.stack([np.arctan2(o64[:, 1], o64[:, 0]), np.arctan2(o64[:, 3], o64[:, 2]),
                  o64[:, 4], o64[:, 5]], 1)
    want = []
    for s, a in zip(S, acts, strict=True):
        acro.state = s.copy()
        want.append(acro.step(int(a))[0])
    got = acrobot.dynamics(torch.as_tensor(obs), torch.as_tensor(acts))
    assert got.dtype == torch.float32 and got.shape == (B, 6)
    np.testing.assert_allclose(got.numpy(), np.stack(want), atol=1e-5, rtol=0)
    # velocities at the clipping bounds were reached, so the clipping was exercised
    assert np.isclose(np.abs(np.stack(want)[:, 5]), 9 * np.pi, atol=1e-5).any()


def test_acrobot_matches_gymnasium_state_float64(acro):
    """From float64 states the equations, RK4, wrap and clip agree to rounding."""
    rng = np.random.default_rng(1)
    B = 400
    S = _acrobot_states(rng, B)
    acts = rng.integers(0, 3, B)
    want = []
    for s, a in zip(S, acts, strict=True):
        acro.state = s.copy()
        acro.step(int(a))
        want.append(acro.state.copy())
    want = np.stack(want)
    assert (np.abs(want[:, :2]) <= np.pi).all()
    got = acrobot.dynamics(torch.as_tensor(_acrobot_obs(S)), torch.as_tensor(acts).reshape(B, 1))
    assert got.dtype == torch.float64
    np.testing.assert_allclose(got.numpy(), _acrobot_obs(want), atol=1e-10, rtol=0)


def test_acrobot_torque_sign_matters(acro):
    """Actions 0 / 1 / 2 are different torques (a wrong mapping would still be 'smooth')."""
    obs = torch.as_tensor(_acrobot_obs(np.zeros((3, 4))))
    nxt = acrobot.dynamics(obs, torch.tensor([0, 1, 2]))
    assert nxt[0, 5] < -0.1 and abs(float(nxt[1, 5])) < 1e-12 and nxt[2, 5] > 0.1


# -- Cartpole: MuJoCo's physics on dm_control's model ---------------------------------------


@pytest.fixture(scope="module")
def cp():
    env = CartpoleSwingupEnv()
    env.reset(seed=0)
    yield env
    env.close()


def _set_state(env, qpos, qvel):
    dm = env.dm_env
    with dm.physics.reset_context():
        dm.physics.data.qpos[:] = qpos
        dm.physics.data.qvel[:] = qvel


def _cartpole_cases(rng, B):
    """Cart anywhere on the rail and past its limits (the slider's constraint active),
    any pole angle, fast; actions partly outside [-1, 1] (clipped by the env)."""
    qpos = np.stack([rng.uniform(-1.85, 1.85, B), rng.uniform(-np.pi, np.pi, B)], 1)
    qvel = np.stack([rng.normal(0, 2, B), rng.normal(0, 6, B)], 1)
    acts = rng.uniform(-1.3, 1.3, (B, 1)).astype(np.float32)
    return qpos, qvel, acts


def test_cartpole_matches_dm_control_physics(cp):
    """float64 observations of the physics state in, the physics state after env.step out."""
    rng = np.random.default_rng(2)
    B = 300
    qpos, qvel, acts = _cartpole_cases(rng, B)
    want = []
    for q, v, a in zip(qpos, qvel, acts, strict=True):
        _set_state(cp, q, v)
        cp.step(a)
        d = cp.dm_env.physics.data
        want.append([d.qpos[0], d.qvel[0], np.cos(d.qpos[1]), np.sin(d.qpos[1]), d.qvel[1]])
    obs = np.stack([qpos[:, 0], qvel[:, 0], np.cos(qpos[:, 1]), np.sin(qpos[:, 1]), qvel[:, 1]], 1)
    got = cartpole.dynamics(torch.as_tensor(obs), torch.as_tensor(acts))
    assert got.dtype == torch.float64 and got.shape == (B, 5)
    np.testing.assert_allclose(got.numpy(), np.array(want), atol=1e-9, rtol=0)


def test_cartpole_matches_gne_env_float32(cp):
    """The env's float32 observations in and out (what the planner sees), to 1e-6; the
    physics is set to the float64 state each float32 observation stands for."""
    rng = np.random.default_rng(3)
    B = 300
    qpos, qvel, acts = _cartpole_cases(rng, B)
    obs, want = [], []
    for q, v, a in zip(qpos, qvel, acts, strict=True):
        _set_state(cp, q, v)
        o = cp._convert(cp.dm_env.task.get_observation(cp.dm_env.physics))
        o64 = o.astype(np.float64)
        _set_state(cp, [o64[0], np.arctan2(o64[3], o64[2])], [o64[1], o64[4]])
        obs.append(o)
        want.append(cp.step(a)[0])
    got = cartpole.dynamics(torch.as_tensor(np.stack(obs)), torch.as_tensor(acts))
    assert got.dtype == torch.float32
    np.testing.assert_allclose(got.numpy(), np.stack(want), atol=1e-6, rtol=0)


def test_cartpole_trajectory_from_reset(cp):
    """A whole episode's steps from the env's start state, the oracle fed each state."""
    rng = np.random.default_rng(4)
    cp.reset(seed=5)
    d = cp.dm_env.physics.data
    obs, acts, want = [], [], []
    for _ in range(200):
        obs.append([d.qpos[0], d.qvel[0], np.cos(d.qpos[1]), np.sin(d.qpos[1]), d.qvel[1]])
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        cp.step(a)
        acts.append(a)
        want.append([d.qpos[0], d.qvel[0], np.cos(d.qpos[1]), np.sin(d.qpos[1]), d.qvel[1]])
    got = cartpole.dynamics(torch.as_tensor(np.array(obs)), torch.as_tensor(np.stack(acts)))
    np.testing.assert_allclose(got.numpy(), np.array(want), atol=1e-9, rtol=0)


def test_cartpole_rows_are_independent_of_batch_and_threads():
    """A row's next state depends on that row only: same bits alone, in a batch, on 0 or
    2 pool threads (each rollout starts from a zero solver warm start)."""
    rng = np.random.default_rng(5)
    qpos, qvel, acts = _cartpole_cases(rng, 257)
    obs = torch.as_tensor(np.stack([qpos[:, 0], qvel[:, 0], np.cos(qpos[:, 1]),
                                    np.sin(qpos[:, 1]), qvel[:, 1]], 1))
    act = torch.as_tensor(acts)
    one, two = MujocoDynamics(nthread=0), MujocoDynamics(nthread=2)
    assert one.n_sub_steps == 1  # dm_control: control timestep 0.01 s = physics timestep
    batch = one(obs, act)
    assert torch.equal(batch, two(obs, act))
    rows = torch.cat([one(obs[i:i + 1], act[i:i + 1]) for i in range(0, 257, 37)])
    assert torch.equal(rows, batch[::37])
    # a 1-D action batch [B] is the same as [B, 1]
    assert torch.equal(one(obs, act.reshape(-1)), batch)


# -- OracleModel ----------------------------------------------------------------------------


@pytest.fixture(scope="module", params=["acrobot", "cartpole"])
def system(request):
    env_cfg = _env_cfg(request.param)
    sysm = make_system(env_cfg, 10)
    sysm.dynamics = env_cfg.dynamics  # the field the loop's System will carry
    yield sysm
    sysm.env.close()


def test_oracle_model_is_the_dynamics(system):
    model = MODELS.make(OracleConfig(), system)
    assert isinstance(model, OracleModel) and model.LEARNS is False
    fn = load_callable(system.dynamics)
    rng = np.random.default_rng(6)
    obs = torch.as_tensor(np.stack([system.env.observation_space.sample() for _ in range(64)]))
    if system.discrete:
        act = torch.as_tensor(rng.integers(0, system.n_actions, 64))
    else:
        act = torch.as_tensor(rng.uniform(-1, 1, (64, system.act_dim)).astype(np.float32))
    nxt = model.step(obs, act)
    assert nxt.shape == obs.shape and nxt.dtype == obs.dtype
    assert torch.equal(nxt, fn(obs, act))
    assert not torch.equal(nxt, obs)
    assert model.fit([]) == {}  # LEARN learns nothing: no stats
    assert model.state_dict() == {}
    model.load_state_dict({})
    with pytest.raises(ValueError):
        model.load_state_dict({"net": 1})


def test_oracle_model_refuses_a_system_without_dynamics():
    with pytest.raises(ConfigError, match="env.dynamics"):
        OracleModel(OracleConfig(), SimpleNamespace(name="mysys", dynamics=None))
    with pytest.raises(ConfigError, match="env.dynamics"):
        OracleModel(OracleConfig(), SimpleNamespace(name="mysys", dynamics="gne.systems.acrobot:nope"))


def test_oracle_model_checks_the_dynamics_shape():
    env_cfg = _env_cfg("acrobot")
    sysm = make_system(env_cfg, 10)
    sysm.dynamics = lambda obs, act: obs[:, :4]  # not a next observation
    with pytest.raises(ConfigError, match="next observation"):
        OracleModel(OracleConfig(), sysm)


def test_oracle_yaml_and_env_yamls():
    node = OmegaConf.load(CONF / "model" / "oracle.yaml")
    assert list(node.defaults) == ["base_oracle", "_self_"]
    body = OmegaConf.masked_copy(node, [k for k in node if k != "defaults"])
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(OracleConfig), body))
    assert isinstance(cfg, OracleConfig) and cfg.kind == "oracle"
    assert _env_cfg("acrobot").dynamics == "gne.systems.acrobot:dynamics"
    assert _env_cfg("cartpole").dynamics == "gne.systems.cartpole:dynamics"
    for name in ("acrobot", "cartpole"):
        assert callable(load_callable(_env_cfg(name).dynamics))
