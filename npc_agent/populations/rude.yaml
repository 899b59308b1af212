population: 1
name: rude
doc: >
  With probability 0.9 an episode a person ignores the convention: walks straight to
  the goal and stands in the way; no hesitation and no patience.
types:
  rude: {speed: 1, hesitation: 0.0, rude: 0.9, noise: 0.0, patience: 0 s, door_patience: 0 s}
