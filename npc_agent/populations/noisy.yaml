population: 1
name: noisy
doc: Polite, but a fifth of the ticks makes a random move.
types:
  noisy: {speed: 1, hesitation: 1.0, rude: 0.0, noise: 0.2, patience: 1.5 s, door_patience: 5 s}
