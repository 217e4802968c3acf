# the guide's Q-softmax at n temperatures (logistic schedule with a linear end)
kind: heating
schedule: logistic
t_min: 0.001
t_knee: 0.05
knee: 0.9
t_max: 10.0
