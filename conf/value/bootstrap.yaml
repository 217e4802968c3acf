# total reward + alpha * V(s_L), V from the guide
kind: bootstrap
alpha: 1.0
