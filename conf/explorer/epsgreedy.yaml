# one ε per rollout (null: the paper's {0.001, 0.01, ..., 0.99}); set `epsilon` for a fixed ε
kind: epsgreedy
eps: null
epsilon: null
