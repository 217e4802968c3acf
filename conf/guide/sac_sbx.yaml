# The default SAC guide (conf/guide/sac.yaml) trained by SBX on JAX instead of LeanSAC: its own
# brick (gne/guides/sac_sbx.py says what differs), ≈ 2.5x the gradient steps per CPU-second at
# 20 steps a call (docs/guide_profile.md "SBX"). Needs the sbx extra.
# The knobs are sac.yaml's, written out (a yaml of another schema cannot be a default of this
# one); tests/test_sbx_guide.py holds the two equal.
# XLA's pool at one thread: its size is not the machine's CPU count (it is in the bits), no spare
# threads spin (gne/guides/sbx_jax.py:start_xla).
defaults:
  - base_sac_sbx
  - _self_

kind: sac  # the hash's (gne/guides/sac_sbx.py: SBXSACConfig)
gamma: 0.99
tau: 0.1
learning_rate: 0.0005
buffer_size: 200000
train_freq: 10
batch_size: 128
target_update_interval: 1000
net_arch: [128, 128]
gradient_steps: 20
ent_coef: auto
steps_per_episode: 150000
n_envs: 50
horizon: 100
learning_starts: 1000
from_scratch: false
real_transitions: true
xla_threads: 1
