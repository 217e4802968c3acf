# Any dm_control suite task by config: env=dmc env.task=<domain>/<task> (gne/systems/dmc.py:
# the suite's observation dict flattened, its action bounds, its time limit off). The suite's
# reward is learned from the traces so far (reward: logged): an MLP, since the suite's
# tolerances (bumps, plateaus, ramps, their products) are not quadratic.
name: ${.task}
id: gne.systems.dmc:DMC-v0
task: pendulum/swingup
reward: logged
reward_model:
  kind: mlp
ignore_termination: true
rbar: 0.5  # the suite's rewards lie in [0, 1]
