population: 1
name: brisk_hesitant
doc: >
  The experiment's mixture (issue 12): 70 % brisk people who hesitate half as long as
  the scenario says (its hesitation delay scaled by 0.5), 30 % hesitant ones (the
  hesitant preset: twice the hesitation delay plus one draw of the seat's extra
  hesitation) who also walk only every second tick.
types:
  brisk: {weight: 0.7, preset: polite, hesitation: 0.5}
  hesitant: {weight: 0.3, preset: hesitant, speed: 2}
