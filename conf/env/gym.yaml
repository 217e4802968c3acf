# Any gymnasium env without a torch reward: env=gym env.id=<id> (Pendulum-v1 by default).
# The env's own reward is learned from the traces so far (reward: logged, an MLP).
# A discrete-action env takes guide=dqn.
name: ${.id}
id: Pendulum-v1
reward: logged
reward_model:
  kind: mlp
ignore_termination: true
rbar: -1.0  # Pendulum-v1's reward lies in [-16.3, 0]; set env.rbar for another id
