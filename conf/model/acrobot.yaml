# the paper's Acrobot model: DMDN(1)det fit on the first 2000 + last 3000 transitions
kind: dmdn
K: 1
hidden: [128, 128]
sampling: det
first: 2000
last: 3000
