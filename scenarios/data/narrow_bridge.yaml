name: narrow_bridge
doc: >
  The NPC and a player approach a one-lane bridge from opposite ends. The player
  intends either to cross at once or to wait at their end until the NPC is over
  (hidden). A gate at the NPC's far end closes at a fixed time, so waiting is
  costly: whoever is not across by then has failed. If both step onto the bridge
  they meet face to face and neither can go on until one backs off.

parameters:
  noise: {default: 0.2, min: 0, max: 0.5, doc: "probability that the player's body language is misread"}
  gate_time: {default: 24 s, doc: "the gate closes this long after the start"}
  crossing: {default: 6 s, doc: "mean time to walk across the bridge"}
  p_cross: {default: 0.5, min: 0, max: 1, doc: "prior probability that the player means to cross first"}

model:
  step: 1 s
  discount: 0.97
  horizon: 60
  variables:
    npc: {values: [approach, at_bridge, on_bridge, across], initial: approach}
    player: {values: [approach, at_bridge, on_bridge, across], initial: approach}
    intent:
      values: [cross, wait]
      initial: {cross: "${p_cross}", wait: "${1 - p_cross}"}
      hidden: true
      doc: "cross: go at once; wait: let the NPC cross first"
    gate: {values: [open, closed], initial: open}
  actions:
    wait: {doc: "stay put"}
    go:
      doc: "walk on: approach -> at_bridge -> on_bridge (crossing itself takes time: npc_crosses)"
      effects:
        - when: npc == approach
          outcomes: [{p: 0.9, set: {npc: at_bridge}}]
        - when: npc == at_bridge
          outcomes: [{p: 0.9, set: {npc: on_bridge}}]
    back:
      doc: "back off the bridge"
      precondition: npc == on_bridge
      outcomes: [{p: 0.9, set: {npc: at_bridge}}]
  events:
    gate_closes:
      when: gate == open
      after: ${gate_time}
      set: {gate: closed}
      priority: 0
    npc_crosses:
      doc: "the NPC walking across; it cannot pass the player on the bridge"
      when: npc == on_bridge and player != on_bridge
      after: {dist: erlang, k: 3, mean: "${crossing}"}
      set: {npc: across}
      priority: 1
    player_arrives:
      agent: player
      when: player == approach
      after: {dist: uniform, low: 2 s, high: 6 s}
      set: {player: at_bridge}
    player_enters:
      agent: player
      doc: "a player who means to cross steps on when ready, NPC on the bridge or not (then they meet face to face); one who waits goes once the NPC is over"
      when: player == at_bridge and (intent == cross or npc == across)
      after: {dist: uniform, low: 1 s, high: 3 s}
      set: {player: on_bridge}
    player_crosses:
      agent: player
      when: player == on_bridge and npc != on_bridge
      after: {dist: erlang, k: 3, mean: "${crossing}"}
      set: {player: across}
      priority: 1
    player_backs_off:
      agent: player
      doc: "face to face, a player who meant to wait backs off quickly, one who meant to cross only slowly"
      when: player == on_bridge and npc == on_bridge
      effects:
        - when: intent == wait
          set: {player: at_bridge}
        - when: intent == cross
          outcomes: [{p: 0.3, set: {player: at_bridge}}]
      after: 2 s
  observations:
    player_seen:
      symbols: [approach, at_bridge, on_bridge, across]
      cases:
        - {when: player == approach, p: {approach: 1}}
        - {when: player == at_bridge, p: {at_bridge: 1}}
        - {when: player == on_bridge, p: {on_bridge: 1}}
        - {p: {across: 1}}
    manner:
      doc: "a player who means to cross walks briskly; one who waits dawdles"
      symbols: [brisk, dawdling]
      cases:
        - {when: intent == cross, p: {brisk: "${1 - noise}", dawdling: "${noise}"}}
        - {p: {brisk: "${noise}", dawdling: "${1 - noise}"}}
    self:
      symbols: [approach, at_bridge, on_bridge, across]
      cases:
        - {when: npc == approach, p: {approach: 1}}
        - {when: npc == at_bridge, p: {at_bridge: 1}}
        - {when: npc == on_bridge, p: {on_bridge: 1}}
        - {p: {across: 1}}
  agents:
    npc:
      kind: npc
      goal: npc == across
      success: 60
      failure: -60
      rewards:
        - {when: npc == on_bridge and player == on_bridge, reward: -5}
    player:
      kind: person
      goal: player == across
      success: 40
      failure: -40
      rewards:
        - {when: npc == on_bridge and player == on_bridge, reward: -5}
  reward:
    weights: {npc: 1, player: 1}
    simultaneous_failure: -20
  terminal: gate == closed or (npc == across and player == across)

# ---------------------------------------------------------------- world (game_server.world)
# A one-lane bridge (11 cells, about 5.5 s at the world's 2 ticks a second,
# the model's crossing) with a gate at its east end that closes on the model's
# gate_closes. The NPC starts on the west bank, the player 7 cells from the gate
# on the east bank (the model's player_arrives); each wants the other bank. A
# player who means to wait dawdles (a move every other tick: the model's manner
# cue) and lets the NPC cross first. docs/world.md describes these sections.
map:
  rows: |
    ###########################
    #.....~~~~~~~~~~~~........#
    #.W...===========G......E.#
    #.....~~~~~~~~~~~~........#
    ###########################
  legend:
    "#": wall
    "~": water
    ".": floor
    "=": {tile: bridge, region: span}
    G: {tile: gate, region: gate_cell}
    W: {tile: floor, spawn: west}
    E: {tile: floor, spawn: east}
  regions:
    span: {glyphs: "=G"}
    west_bank: {rect: [1, 1, 5, 3]}
    east_bank: {rect: [18, 1, 25, 3]}
    west_end: {rect: [4, 1, 5, 3]}
    east_end: {rect: [18, 1, 19, 3]}

world:
  tick_hz: 2
  max_seconds: 40
  deadlock_seconds: 6
  objects:
    gate:
      kind: gate
      cells: gate_cell
      states: [open, closed]
      initial: open
      blocking: [closed]
      timers: [{in: open, on: gate_closes, to: closed}]
      timer_visible: true
  end: [{object: gate, state: closed}]
  intentions:
    intent: {prior: {cross: "${p_cross}", wait: "${1 - p_cross}"}}
  seats:
    npc_0:
      role: npc
      name: Robot
      glyph: R
      spawn: west
      goal: {text: "Cross to the east bank before the gate closes", region: east_bank, check: reach}
      model_agent: npc
      scripted: {convention: bridge, bridge: span}
    player_0:
      role: person
      name: Walker
      glyph: P
      spawn: east
      intention: intent
      goals:
        cross: {text: "Cross to the west bank before the gate closes; go at once", region: west_bank, check: reach}
        wait: {text: "Cross to the west bank before the gate closes; let the robot cross first", region: west_bank, check: reach}
      model_agent: player
      scripted:
        convention: bridge
        bridge: span
        yield_intentions: [wait]
        dawdle_intentions: [wait]
        dawdle_speed: 2
        extra_hesitation: {dist: lognormal, mean: 4 s, cv: 0.5}   # a hesitant walker stands this long before setting off

grounding:
  observer: npc_0
  features:
    gate_open: {object_state: {object: gate, state: open}}
    npc_across: {in_region: {region: east_bank}}
    npc_on_bridge: {in_region: {region: span}}
    npc_at_bridge: {in_region: {region: west_end}}
    npc_distance_to_east: {distance: {region: east_bank}}
    player_across: {in_region: {agent: player_0, region: west_bank}}
    player_on_bridge: {in_region: {agent: player_0, region: span}}
    player_at_bridge: {in_region: {agent: player_0, region: east_end}}
    player_pace: {moves_in: {agent: player_0, ticks: 4}}
    gate_open_seconds: {time_in_state: {object: gate}}
  abstraction:                   # the model's variables read from the world as truth (no noise)
    npc:
      - {when: {npc_across: true}, value: across}
      - {when: {npc_on_bridge: true}, value: on_bridge}
      - {when: {npc_at_bridge: true}, value: at_bridge}
      - {value: approach}
    player:
      - {when: {player_across: true}, value: across}
      - {when: {player_on_bridge: true}, value: on_bridge}
      - {when: {player_at_bridge: true}, value: at_bridge}
      - {value: approach}
    intent: {intention: intent}
    gate:
      - {when: {gate_open: true}, value: open}
      - {value: closed}
  observations:
    player_seen:
      rules:
        - {when: {player_across: true}, symbol: across}
        - {when: {player_on_bridge: true}, symbol: on_bridge}
        - {when: {player_at_bridge: true}, symbol: at_bridge}
        - {symbol: approach}
    manner:                      # a player who means to cross walks briskly (and stands ready at the
      rules:                     # bridge's end); one who waits dawdles and hangs back
        - {when: {player_pace: 4}, symbol: brisk}
        - {when: {player_pace: 3}, symbol: brisk}
        - {when: {player_at_bridge: true}, symbol: brisk}
        - {symbol: dawdling}
      noise:
        - {among: [brisk, dawdling], p: noise}
    self:
      rules:
        - {when: {npc_across: true}, symbol: across}
        - {when: {npc_on_bridge: true}, symbol: on_bridge}
        - {when: {npc_at_bridge: true}, symbol: at_bridge}
        - {symbol: approach}
  actions:
    wait: stay
    # timed_by: in the model the NPC gets across by the timed event npc_crosses whatever
    # it does; on the grid it has to walk, so a wait on the bridge is carried out as go
    go: {toward: east_bank, noop: stay, timed_by: npc_crosses}
    back: {away: east_bank, noop: stay}
