# a run of a few seconds, for tests and demos
N: 3
T: 40
n: 16
L: 4
