population: 1
name: hesitant
doc: >
  Twice the scenario's hesitation delay (plus one draw of its extra hesitation where
  the seat has one); a boarder waits 3 s of stillness and 6 s for someone by the door.
types:
  hesitant: {speed: 1, hesitation: 2.0, rude: 0.0, noise: 0.0, patience: 3 s, door_patience: 6 s}
