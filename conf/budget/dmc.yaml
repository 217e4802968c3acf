# Cartpole's protocol for any dm_control task (the suite's episodes are 1000 steps)
N: 35
T: 1000
n: 500
L: 20
