name: b
