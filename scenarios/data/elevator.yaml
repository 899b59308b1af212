name: elevator
doc: >
  The seed's section 5.4 with what it says the POMDP was missing. A robot waits
  outside a lift whose door has just opened; one passenger is inside and intends
  either to get off here or to stay on (hidden). The door closes on a timer
  (deterministic, door_time), the passenger takes a distributed time to step out,
  and the robot, if it moves into the doorway too early, blocks the passenger's
  way out. Rewards as in the seed: +60/-60 for the robot boarding before the door
  closes, +40/-40 for the passenger ending where they intended, added up.
  Observation noise on the passenger's intention is the parameter noise (10-40%).

parameters:
  noise: {default: 0.1, min: 0, max: 0.5, doc: "probability that a cue about the passenger's intention is wrong"}
  door_time: {default: 8 s, doc: "the door stays open this long after it opens"}
  exit_low: {default: 1 s, doc: "a passenger who gets off starts stepping out after at least this long"}
  exit_high: {default: 4 s, doc: "... and at most this long"}
  p_exit: {default: 0.5, min: 0, max: 1, doc: "prior probability that the passenger gets off here"}
  move_success: {default: 0.9, min: 0, max: 1, doc: "probability that one move step of the robot succeeds"}

model:
  step: 1 s
  discount: 0.95
  horizon: 30
  variables:
    door: {values: [open, closed], initial: open}
    robot: {values: [outside, doorway, inside], initial: outside, doc: "doorway: the robot stands in the door and blocks it"}
    passenger: {values: [inside, outside], initial: inside}
    intent:
      values: [exit, stay]
      initial: {exit: "${p_exit}", stay: "${1 - p_exit}"}
      hidden: true
      doc: "the passenger's goal: get off at this floor or ride on"
  actions:
    wait: {doc: "stay where it is"}
    move:
      doc: "one step toward the cabin: outside -> doorway -> inside"
      effects:
        - when: robot == outside
          outcomes: [{p: "${move_success}", set: {robot: doorway}}]
        - when: robot == doorway
          outcomes: [{p: "${move_success}", set: {robot: inside}}]
    back:
      doc: "step back out of the doorway"
      precondition: robot == doorway
      outcomes: [{p: "${move_success}", set: {robot: outside}}]
  events:
    door_closes:
      doc: "the door's timer"
      when: door == open
      after: ${door_time}
      set: {door: closed}
      priority: 1
    passenger_exits:
      doc: "a passenger who gets off steps out, unless the robot stands in the way"
      agent: passenger
      when: door == open and intent == exit and passenger == inside and robot == outside
      after: {dist: uniform, low: "${exit_low}", high: "${exit_high}"}
      set: {passenger: outside}
      priority: 2
  observations:
    cue:
      doc: "what the robot sees of the lift (the seed's ec, px, ps, ee)"
      symbols: [ec, px, ps, ee]
      cases:
        - {when: door == closed, p: {ec: 1}}
        - {when: passenger == outside, p: {ee: 1}}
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
    passenger:
      kind: person
      goal: (intent == exit and passenger == outside) or (intent == stay and passenger == inside)
      success: 40
      failure: -40
  reward: {weights: {robot: 1, passenger: 1}}
  terminal: door == closed

# ---------------------------------------------------------------- world (game_server.world)
# The lift has just arrived: its door is open and closes on the model's
# door_closes; the passenger inside gets off (after passenger_exits) or rides
# on, as the model's intent prior says; the robot (npc_0) waits in the lobby and
# wants to be in the cabin when the door closes. docs/world.md describes these sections.
map:
  rows: |
    #########
    #LPLLLLL#
    #LLLLLLL#
    ####D####
    #.......#
    #.N.....#
    #.......#
    #########
  legend:
    "#": wall
    L: {tile: lift, region: cabin}
    P: {tile: lift, region: cabin, spawn: passenger}
    D: {tile: door, region: doorway}
    ".": {tile: floor, region: lobby}
    N: {tile: floor, region: lobby, spawn: robot}

world:
  tick_hz: 4
  max_seconds: 30
  deadlock_seconds: 5
  end_on_goals: false           # goals are judged when the door closes
  objects:
    lift_door:
      kind: door
      cells: doorway
      states: [open, closed]
      initial: open
      blocking: [closed]
      timers: [{in: open, on: door_closes, to: closed}]
      timer_visible: true       # people see the countdown, as on the bridge and in the queue
  end: [{object: lift_door, state: closed}]
  intentions:
    intent: {prior: {exit: "${p_exit}", stay: "${1 - p_exit}"}}
  seats:
    npc_0:
      role: npc
      name: Robot
      glyph: R
      spawn: robot
      goal: {text: "Get into the lift before the door closes", region: cabin, check: end}
      model_agent: robot
      scripted: {convention: lift_boarder}
    player_0:
      role: person
      name: Passenger
      glyph: P
      spawn: passenger
      intention: intent
      goals:
        exit: {text: "Get off at this floor before the door closes", region: lobby, check: end}
        stay: {text: "Ride on to another floor", region: cabin, check: end}
      model_agent: passenger
      scripted: {convention: lift_passenger, hesitation: passenger_exits}

grounding:
  observer: npc_0
  features:
    door_open: {object_state: {object: lift_door, state: open}}
    npc_in_cabin: {in_region: {region: cabin}}
    npc_in_doorway: {in_region: {region: doorway}}
    npc_distance_to_cabin: {distance: {region: cabin}}
    passenger_in_cabin: {in_region: {agent: player_0, region: cabin}}
    passenger_in_doorway: {in_region: {agent: player_0, region: doorway}}
    passenger_distance_to_door: {distance: {agent: player_0, region: doorway}}
    passenger_toward_door: {moved_toward: {agent: player_0, region: doorway}}
    door_open_seconds: {time_in_state: {object: lift_door}}
  abstraction:                  # the model's variables read from the world as truth (no noise)
    door:
      - {when: {door_open: true}, value: open}
      - {value: closed}
    robot:
      - {when: {npc_in_cabin: true}, value: inside}
      - {when: {npc_in_doorway: true}, value: doorway}
      - {value: outside}
    passenger:                  # in the doorway the passenger has not got off yet
      - {when: {passenger_in_cabin: false, passenger_in_doorway: false}, value: outside}
      - {value: inside}
    intent: {intention: intent}
  observations:
    cue:                        # the passenger's intention shows in where they stand and go
      rules:
        - {when: {door_open: false}, symbol: ec}
        - {when: {passenger_in_cabin: false, passenger_in_doorway: false}, symbol: ee}
        - {when: {passenger_in_doorway: true}, symbol: px}
        - {when: {passenger_toward_door: true}, symbol: px}
        - {when: {passenger_distance_to_door: 1}, symbol: px}
        - {symbol: ps}
      noise:
        - {among: [px, ps], p: noise}
    position:
      rules:
        - {when: {npc_in_cabin: true}, symbol: inside}
        - {when: {npc_in_doorway: true}, symbol: doorway}
        - {symbol: outside}
  actions:
    # noop: stay -- where the model says the action does nothing (move once inside,
    # back anywhere but the doorway) the NPC stands still: the policy does not care
    # which no-op it names, the grid does (back = walk away from the cabin)
    move: {toward: cabin, noop: stay}
    wait: stay
    back: {away: cabin, noop: stay}
