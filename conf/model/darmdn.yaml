kind: darmdn
K: 1
