# the paper's Cartpole swing-up protocol
N: 35
T: 1000
n: 500
L: 20
