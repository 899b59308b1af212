name: auto_door
doc: >
  A house with an automatic door. The robot waits in the street outside and wants
  to get into the house; one person is inside and intends either to come out
  (exit) or to stay in (hidden). The door is closed; it opens after a short,
  distributed delay (its sensor notices someone), stays open for hold_time and
  closes again, then opens again, and so on. The person who comes out takes a
  distributed time to start and does not step into a doorway the robot stands in.
  So the robot should go in while the door is open but not plant itself in the
  doorway while someone is about to come out. Rewards: +60/-60 for the robot
  getting in, a small cost per second outside, +40/-40 for the person ending
  where they intended, added up.

parameters:
  noise: {default: 0.15, min: 0, max: 0.5, doc: "probability that a cue about the person's intention is wrong"}
  hold_time: {default: 4 s, doc: "the door stays open this long once it has opened"}
  open_low: {default: 1 s, doc: "the closed door opens after at least this long"}
  open_high: {default: 2 s, doc: "... and at most this long"}
  exit_low: {default: 1 s, doc: "a person who comes out starts after at least this long with the door open"}
  exit_high: {default: 3 s, doc: "... and at most this long"}
  p_exit: {default: 0.5, min: 0, max: 1, doc: "prior probability that the person comes out"}
  move_success: {default: 0.9, min: 0, max: 1, doc: "probability that one move step of the robot succeeds"}

model:
  step: 1 s
  discount: 0.95
  horizon: 30
  variables:
    door: {values: [closed, open], initial: closed}
    robot: {values: [outside, doorway, inside], initial: outside, doc: "doorway: the robot stands in the door and blocks it"}
    person: {values: [inside, outside], initial: inside}
    intent:
      values: [exit, stay]
      initial: {exit: "${p_exit}", stay: "${1 - p_exit}"}
      hidden: true
      doc: "the person's goal: come out of the house, or stay in"
  actions:
    wait: {doc: "stay where it is"}
    move:
      doc: "one step toward the house: outside -> doorway (only through an open door) -> inside"
      effects:
        - when: robot == outside and door == open
          outcomes: [{p: "${move_success}", set: {robot: doorway}}]
        - when: robot == doorway
          outcomes: [{p: "${move_success}", set: {robot: inside}}]
    back:
      doc: "step back out of the doorway"
      precondition: robot == doorway
      outcomes: [{p: "${move_success}", set: {robot: outside}}]
  events:
    door_opens:
      doc: "the sensor notices someone and the door opens"
      when: door == closed
      after: {dist: uniform, low: "${open_low}", high: "${open_high}"}
      set: {door: open}
      priority: 1
    door_closes:
      doc: "the door's hold timer"
      when: door == open
      after: ${hold_time}
      set: {door: closed}
      priority: 1
    person_exits:
      doc: "a person who comes out steps through the open door, unless the robot stands in it"
      agent: person
      when: door == open and intent == exit and person == inside and robot != doorway
      after: {dist: uniform, low: "${exit_low}", high: "${exit_high}"}
      set: {person: outside}
      priority: 2
  observations:
    cue:
      doc: "what the robot sees through the door: closed (dc), the person heading out (px) or not (ps), out (pe)"
      symbols: [dc, px, ps, pe]
      cases:
        - {when: person == outside, p: {pe: 1}}
        - {when: door == closed, p: {dc: 1}}
        - {when: intent == exit, p: {px: "${1 - noise}", ps: "${noise}"}}
        - {when: intent == stay, p: {px: "${noise}", ps: "${1 - noise}"}}
    position:
      doc: "the robot knows where it stands"
      symbols: [outside, doorway, inside]
      cases:
        - {when: robot == outside, p: {outside: 1}}
        - {when: robot == doorway, p: {doorway: 1}}
        - {when: robot == inside, p: {inside: 1}}
  agents:
    robot:
      kind: npc
      goal: robot == inside
      success: 60
      failure: -60
      rewards:
        - {when: robot != inside, reward: -1}
    person:
      kind: person
      goal: (intent == exit and person == outside) or (intent == stay and person == inside)
      success: 40
      failure: -40
  reward: {weights: {robot: 1, person: 1}}
  terminal: robot == inside and (intent == stay or person == outside)

# ---------------------------------------------------------------- world (game_server.world)
# The house's door (D) is closed; it opens on door_opens, closes on door_closes and
# opens again. The person (P) inside comes out or stays as the intent prior says;
# the robot (N) in the street wants to be inside. The episode ends when every goal
# holds (the robot inside, the person where they intended) or after max_seconds.
# It is the house on harbour's east road (docs/world.md, "The town").
map:
  rows: |
    ###############
    #.............#
    #.............#
    #......P......#
    #.............#
    #.............#
    #.............#
    #.............#
    #######D#######
    #ooooooooooooo#
    #ooooooNoooooo#
    ###############
  legend:
    "#": wall
    ".": {tile: floor, region: inside}
    P: {tile: floor, region: inside, spawn: person}
    D: {tile: door, region: doorway}
    o: {tile: floor, region: outside}
    N: {tile: floor, region: outside, spawn: robot}
  regions:
    porch: {rect: [6, 9, 8, 10]}    # in front of the door: where one waits to go in
    hall: {rect: [7, 7, 7, 7]}      # inside by the door: where one waits to come out

world:
  tick_hz: 4
  max_seconds: 40
  deadlock_seconds: 6
  end_on_goals: true
  objects:
    house_door:
      kind: door
      cells: doorway
      states: [closed, open]
      initial: closed
      blocking: [closed]
      timers:
        - {in: closed, on: door_opens, to: open}
        - {in: open, on: door_closes, to: closed}
      timer_visible: true
  intentions:
    intent: {prior: {exit: "${p_exit}", stay: "${1 - p_exit}"}}
  seats:
    npc_0:
      role: npc
      name: Robot
      glyph: R
      spawn: robot
      goal: {text: "Get into the house", region: inside, check: reach}
      model_agent: robot
      scripted: {convention: lift_boarder}
    player_0:
      role: person
      name: Resident
      glyph: P
      spawn: person
      intention: intent
      goals:
        exit: {text: "Come out of the house into the street", region: outside, check: reach}
        stay: {text: "Stay in the house", region: inside, check: end}
      model_agent: person
      scripted: {convention: lift_passenger, hesitation: person_exits}

grounding:
  observer: npc_0
  features:
    door_open: {object_state: {object: house_door, state: open}}
    npc_inside: {in_region: {region: inside}}
    npc_in_doorway: {in_region: {region: doorway}}
    person_inside: {in_region: {agent: player_0, region: inside}}
    person_in_doorway: {in_region: {agent: player_0, region: doorway}}
    person_distance_to_door: {distance: {agent: player_0, region: doorway}}
    person_toward_door: {moved_toward: {agent: player_0, region: doorway}}
  abstraction:                  # the model's variables read from the world as truth (no noise)
    door:
      - {when: {door_open: true}, value: open}
      - {value: closed}
    robot:
      - {when: {npc_inside: true}, value: inside}
      - {when: {npc_in_doorway: true}, value: doorway}
      - {value: outside}
    person:                     # in the doorway the person has not come out yet
      - {when: {person_inside: false, person_in_doorway: false}, value: outside}
      - {value: inside}
    intent: {intention: intent}
  observations:
    cue:
      rules:
        - {when: {person_inside: false, person_in_doorway: false}, symbol: pe}
        - {when: {door_open: false}, symbol: dc}
        - {when: {person_in_doorway: true}, symbol: px}
        - {when: {person_toward_door: true}, symbol: px}
        - {when: {person_distance_to_door: 1}, symbol: px}
        - {symbol: ps}
      noise:
        - {among: [px, ps], p: noise}
    position:
      rules:
        - {when: {npc_inside: true}, symbol: inside}
        - {when: {npc_in_doorway: true}, symbol: doorway}
        - {symbol: outside}
  actions:
    move: {toward: inside, noop: stay}
    wait: stay
    back: {away: inside, noop: stay}
