kind: dmdn
K: 1
