# the paper's Acrobot protocol
N: 100
T: 200
n: 100
L: 10
