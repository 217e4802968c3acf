kind: total
