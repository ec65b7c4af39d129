sense:
  seed: 2147483647
