population: 1
name: slow
doc: Polite, but moves only every third tick.
types:
  slow: {speed: 3, hesitation: 1.0, rude: 0.0, noise: 0.0, patience: 1.5 s, door_patience: 5 s}
