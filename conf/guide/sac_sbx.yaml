# The default SAC guide (conf/guide/sac.yaml) trained by SBX on JAX instead of LeanSAC:
# the same knobs, SBX's SAC (gne/guides/sbx_sac.py says what differs), ≈ 2.5x the gradient
# steps per CPU-second at 20 steps a call (docs/guide_profile.md "SBX"). Needs the sbx extra.
# XLA's pool at one thread: its size is not the machine's CPU count (it is in the bits), no spare
# threads spin (gne/guides/sbx_sac.py:start_xla).
defaults:
  - sac
  - _self_

backend: sbx
xla_threads: 1
