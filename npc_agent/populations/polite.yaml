population: 1
name: polite
doc: >
  Everyone follows the scenario's convention: no extra hesitation, a boarder lets the
  people inside stand still 1.5 s before walking in and lets someone waiting by the
  door get off first for 5 s. The delays are the world's own (the scenario's).
types:
  polite: {speed: 1, hesitation: 1.0, rude: 0.0, noise: 0.0, patience: 1.5 s, door_patience: 5 s}
