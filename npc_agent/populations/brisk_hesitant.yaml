population: 1
name: brisk_hesitant
scenario: elevator
doc: >
  The experiment's mixture (issue 12): 70 % brisk passengers who step out after
  0.5-1.5 s, 30 % hesitant ones whose hesitation is lognormal (mean 5 s, cv 0.7),
  who walk every second tick and wait longer before boarding.
types:
  brisk:
    weight: 0.7
    preset: polite
    delays: {passenger_exits: {dist: uniform, low: 0.5 s, high: 1.5 s}}
  hesitant:
    weight: 0.3
    preset: hesitant
    hesitation: 1.0
    speed: 2
    patience: 3 s
    delays: {passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}}
