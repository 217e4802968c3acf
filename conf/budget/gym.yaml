# Acrobot's short protocol, with Pendulum-v1's own episode length
N: 20
T: 200
n: 100
L: 10
