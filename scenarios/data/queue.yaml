name: queue
doc: >
  A line at a shop counter that closes at a fixed time. People stand near the
  line; each is either queuing or just browsing (hidden). The NPC wants to be
  served before closing. Joining the end of the line is polite but, if the
  person at its end is only browsing, the NPC stands behind someone who is not
  going anywhere until they wander off; walking straight to the counter is fast
  but cuts in front of anyone who is really queuing. The counter serves the
  first queuing person (person 1 is nearest the counter), then the next.

parameters:
  people: {default: 2, min: 1, max: 8, doc: "how many people stand near the line"}
  noise: {default: 0.25, min: 0, max: 0.5, doc: "probability that a person's posture is misread"}
  p_queue: {default: 0.6, min: 0, max: 1, doc: "prior probability that a person near the line is queuing"}
  close_time: {default: 40 s, doc: "the counter closes this long after the start"}
  service_mean: {default: 6 s, doc: "mean service time at the counter"}
  step: {default: 2 s, doc: "the NPC's decision step"}

model:
  step: ${step}
  discount: 0.97
  horizon: 40
  indices:
    i: "1..${people}"
    j: "1..${people}"      # a second name for the same people, for any(j: ...) inside an {i} entry
  variables:
    counter: {values: [open, closed], initial: open}
    npc: {values: [aside, in_line, at_counter, served], initial: aside}
    "intent_{i}":
      values: [queuing, browsing]
      initial: {queuing: "${p_queue}", browsing: "${1 - p_queue}"}
      hidden: true
    "status_{i}":
      values: [waiting, served, gone]
      initial: waiting
      doc: "waiting: standing near the line (queuing or not); gone: a browser who wandered off"
  actions:
    wait: {doc: "stand aside and watch"}
    join:
      doc: "join the end of the line"
      precondition: npc == aside
      set: {npc: in_line}
    cut:
      doc: "walk straight to the counter"
      precondition: npc == aside or npc == in_line
      set: {npc: at_counter}
  events:
    closes:
      when: counter == open
      after: ${close_time}
      set: {counter: closed}
      priority: 0
    serve:
      doc: "the counter serves whoever is at it, else the first queuing person, else the NPC if it is in line and nobody stands before it"
      when: >
        counter == open and (npc == at_counter or npc == in_line
        or any(j: intent_{j} == queuing and status_{j} == waiting))
      after: {dist: lognormal, mean: "${service_mean}", cv: 0.4}
      effects:
        - when: npc == at_counter
          set: {npc: served}
        - for_each: i
          when: "intent_{i} == queuing and status_{i} == waiting"
          set: {"status_{i}": served}
        - when: "npc == in_line and all(j: status_{j} != waiting)"
          set: {npc: served}
      priority: 1
    "wanders_off_{i}":
      agent: "person_{i}"
      doc: "a browser leaves the line area after a while"
      when: "counter == open and intent_{i} == browsing and status_{i} == waiting"
      after: {dist: uniform, low: 4 s, high: 30 s}
      set: {"status_{i}": gone}
      priority: 2
  observations:
    "posture_{i}":
      symbols: [facing_counter, looking_around, away]
      cases:
        - {when: "status_{i} != waiting", p: {away: 1}}
        - {when: "intent_{i} == queuing", p: {facing_counter: "${1 - noise}", looking_around: "${noise}"}}
        - {p: {facing_counter: "${noise}", looking_around: "${1 - noise}"}}
  agents:
    npc:
      kind: npc
      goal: npc == served
      success: 60
      failure: -60
    "person_{i}":
      kind: person
      goal: "intent_{i} == browsing or status_{i} == served"
      success: 40
      failure: -40
      rewards:
        - {action: cut, when: "npc != at_counter and intent_{i} == queuing and status_{i} == waiting", reward: -30}
  reward:
    simultaneous_failure: -20
  terminal: "counter == closed or (npc == served and all(j: not (intent_{j} == queuing and status_{j} == waiting)))"

# ---------------------------------------------------------------- world (game_server.world)
# The counter's top row serves whoever stands at S (a delay of the model's
# serve) until it closes (the model's closes). Person i (seat player_{i-1})
# starts at the map's glyph i: persons 1..5 stand in the line, 1 right behind S,
# the others behind them; persons 6..8 stand beside it. Each is queuing or only
# browsing (the model's intent_i). A browser stands about and wanders off after
# the model's wanders_off_i; a queuing person moves up, is served and leaves by X.
# Entries with {i} are written once per person, as in the model (people: 1..8).
# docs/world.md describes these sections.
map:
  rows: |
    #############
    #CCCCCCCCCCC#
    #.....S.....#
    #.....1.....#
    #.....2.....#
    #....63.....#
    #....74.....#
    #....85.....#
    #N........xX#
    #.........xX#
    #############
  legend:
    "#": wall
    C: {tile: counter, region: counter}
    ".": floor
    S: {tile: floor, region: service}
    "1": {tile: floor, region: line, spawn: person_1}
    "2": {tile: floor, region: line, spawn: person_2}
    "3": {tile: floor, region: line, spawn: person_3}
    "4": {tile: floor, region: line, spawn: person_4}
    "5": {tile: floor, region: line, spawn: person_5}
    "6": {tile: floor, spawn: person_6}
    "7": {tile: floor, spawn: person_7}
    "8": {tile: floor, spawn: person_8}
    X: {tile: floor, region: exit}
    x: {tile: floor, region: exit}
    N: {tile: floor, spawn: npc}
  regions:
    queue_area: {glyphs: "S12345"}

world:
  tick_hz: 2
  max_seconds: 60
  deadlock_seconds: 6
  objects:
    shop:
      kind: counter
      cells: counter
      states: [open, closed]
      initial: open
      timers: [{in: open, on: closes, to: closed}]
      serves: {region: service, on: serve, while: open}
      timer_visible: true
  end: [{object: shop, state: closed}]
  intentions:
    "intent_{i}": {prior: {queuing: "${p_queue}", browsing: "${1 - p_queue}"}}
  seats:
    npc_0:
      role: npc
      name: Robot
      glyph: R
      spawn: npc
      goal: {text: "Get served before the shop closes", served: shop, check: reach}
      model_agent: npc
      scripted: {convention: queue, exit: exit}
    "player_{i-1}":
      role: person
      name: Shopper
      glyph: "{i}"
      spawn: "person_{i}"
      intention: "intent_{i}"
      goals:
        queuing: {text: "You are queuing: get served before the shop closes", served: shop}
        browsing: {text: "You are only browsing: look around, leave when you like", always: true}
      model_agent: "person_{i}"
      scripted:
        convention: queue
        exit: exit
        browse_for: "wanders_off_{i}"
        extra_hesitation: {dist: lognormal, mean: 4 s, cv: 0.5}   # a hesitant person stands this long before moving up

grounding:
  observer: npc_0
  features:
    shop_open: {object_state: {object: shop, state: open}}
    npc_served: {served: {}}
    npc_in_line: {in_region: {region: line}}
    npc_at_counter: {in_region: {region: service}}
    npc_distance_to_counter: {distance: {region: service}}
    people_in_line: {count_in_region: {region: queue_area}}
    "p{i}_served": {served: {agent: "player_{i-1}"}}
    "p{i}_in_line": {in_region: {agent: "player_{i-1}", region: queue_area}}
    "p{i}_gap_ahead": {free_ahead: {agent: "player_{i-1}", region: service}}
    "p{i}_still": {stood_still: {agent: "player_{i-1}", ticks: 2}}
    shop_open_seconds: {time_in_state: {object: shop}}
    "p{i}_at_exit": {in_region: {agent: "player_{i-1}", region: exit}}
    "p{i}_toward_counter": {moved_toward: {agent: "player_{i-1}", region: service}}
  abstraction:                   # the model's variables read from the world as truth (no noise)
    counter:
      - {when: {shop_open: true}, value: open}
      - {value: closed}
    npc:
      - {when: {npc_served: true}, value: served}
      - {when: {npc_at_counter: true}, value: at_counter}
      - {when: {npc_in_line: true}, value: in_line}
      - {value: aside}
    "intent_{i}": {intention: "intent_{i}"}
    "status_{i}":                # a browser who wandered off has reached the exit
      - {when: {"p{i}_served": true}, value: served}
      - {when: {"p{i}_at_exit": true}, value: gone}
      - {value: waiting}
  observations:
    "posture_{i}":               # a queuing person closes gaps; a browser leaves them open
      rules:
        - {when: {"p{i}_served": true}, symbol: away}
        - {when: {"p{i}_in_line": false, "p{i}_toward_counter": true}, symbol: facing_counter}
        - {when: {"p{i}_in_line": false}, symbol: away}
        - {when: {"p{i}_gap_ahead": true, "p{i}_still": true}, symbol: looking_around}
        - {symbol: facing_counter}
      noise:
        - {among: [facing_counter, looking_around], p: noise}
  actions:
    wait: stay
    # persist: the NPC has no observation of its own place (join puts it in line in one
    # model step, the walk there takes longer), so a wait after join or cut goes on
    # carrying it out (walk to the end of the line, then move up with it)
    join: {queue_end: {line: line, front: service}, noop: stay, persist: true}
    cut: {toward: service, noop: stay, persist: true}
