name: harbour
doc: >
  A river town of 84x42 cells on the ground floor and a 40x16 upper floor. West of
  the river: a lift to the upper floor, a bakery and a grocer (each a queue at a
  counter); two one-lane bridges cross the river; east of it, houses, one with an
  automatic door (an encounter zone). Upstairs: the
  lift's other end and the post office's counter. Each encounter zone places a
  shipped scenario's map on the town; walking into a zone's trigger region starts
  an occurrence of that scenario there while the rest of the town goes on.
  docs/world.md ("The town") describes the format.

tick_hz: 4              # the lift runs at 4 Hz; the bridge and the queues at 2 (every other town tick)
max_people: 64

levels:
  ground:
    map:
      rows: |
        ####################################################################################
        #.......................................~~~~~~~~~~~~...............................#
        #...#########.......#############.......~~~~~~~~~~~~...............................#
        #...#_______#.......#CCCCCCCCCCC#.......~~~~~~~~~~~~...............................#
        #...#_______#.......#...........#.......~~~~~~~~~~~~............###############....#
        #...####+####.......#...........#.......~~~~~~~~~~~~............#.............#....#
        #...#.......#.......#...........#.######~~~~~~~~~~~~#########...#.............#....#
        #...#.......#.......#...........#.......~~~~~~~~~~~~............#.............#....#
        #...#.......#.......#...........#.......===========|............#.............#....#
        #...####.####.......#...........#.......~~~~~~~~~~~~............#.............#....#
        #...................#...........#.######~~~~~~~~~~~~#########...#.............#....#
        #...................#...........#.......~~~~~~~~~~~~............#.............#....#
        #...................#.#########.#.......~~~~~~~~~~~~............#######+#######....#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~....##+##......................#
        #.......................................~~~~~~~~~~~~....#...#......................#
        #.............sssss.....................~~~~~~~~~~~~....#...#......................#
        #.......................................~~~~~~~~~~~~....#...#......................#
        #.......................................~~~~~~~~~~~~....#...#......................#
        #.......................................~~~~~~~~~~~~....#...#......................#
        #.......................................~~~~~~~~~~~~....#####......................#
        #.......................................~~~~~~~~~~~~...............................#
        #...#############.....#####+#####.......~~~~~~~~~~~~............###############....#
        #...#CCCCCCCCCCC#.....#.........#.......~~~~~~~~~~~~............#.............#....#
        #...#...........#.....#.........#.......~~~~~~~~~~~~............#.............#....#
        #...#...........#.....#.........#.......~~~~~~~~~~~~............#.............#....#
        #...#...........#.....#.........#.######~~~~~~~~~~~~#########...#.............#....#
        #...#...........#.....#.........#.......~~~~~~~~~~~~............+.............#....#
        #...#...........#.....#.........#.......===========|............#.............#....#
        #...#...........#.....#.........#.......~~~~~~~~~~~~............#.............#....#
        #...#...........#.....###########.######~~~~~~~~~~~~#########...#.............#....#
        #...#...........#.......................~~~~~~~~~~~~............#.............#....#
        #...#.#########.#.......................~~~~~~~~~~~~............###############....#
        #.......................................~~~~~~~~~~~~...............................#
        #...................hhhhhhhh............~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        #.......................................~~~~~~~~~~~~...............................#
        ####################################################################################
      legend:
        "#": wall
        ".": floor
        "~": water
        "=": bridge
        "|": gate
        "_": lift
        "+": door
        C: counter
        s: {tile: floor, region: square, spawn: square}
        h: {tile: floor, spawn: homes}
      regions:
        bakery_door: {rect: [21, 11, 21, 11]}
        grocer_door: {rect: [5, 35, 5, 35]}
  upper:
    map:
      rows: |
        ########################################
        #......................................#
        #...#########.......#############......#
        #...#_______#.......#CCCCCCCCCCC#......#
        #...#_______#.......#...........#......#
        #...####+####.......#...........#......#
        #...#.......#.......#...........#......#
        #...#.......#.......#...........#......#
        #...#.......#.......#...........#......#
        #...####.####.......#...........#......#
        #...................#...........#......#
        #...................#...........#......#
        #...................#.#########.#......#
        #......................................#
        #......................................#
        ########################################
      legend:
        "#": wall
        ".": floor
        "~": water
        "=": bridge
        "|": gate
        "_": lift
        "+": door
        C: counter
      regions:
        office_door: {rect: [21, 11, 21, 11]}

zones:
  lift_ground:
    scenario: elevator
    level: ground
    at: [4, 2]
    triggers:
      - {region: lobby, seats: [npc_0]}        # waiting in the lobby calls the lift: you board it
      - {region: cabin, seats: [player_0]}     # arriving from upstairs: you are the passenger
    link: {region: cabin, to: lift_upper}      # whoever is in the cabin when the door closes rides up
    cooldown: 6 s
    idle: {lift_door: closed}
  lift_upper:
    scenario: elevator
    level: upper
    at: [4, 2]
    triggers:
      - {region: lobby, seats: [npc_0]}
      - {region: cabin, seats: [player_0]}
    link: {region: cabin, to: lift_ground}
    cooldown: 6 s
    idle: {lift_door: closed}
  bridge_north:
    scenario: narrow_bridge
    level: ground
    at: [34, 6]
    triggers:
      - {region: west_end, seats: [npc_0]}     # coming from the west you cross as the NPC seat does
      - {region: east_end, seats: [player_0]}
    cooldown: 4 s
  bridge_south:
    scenario: narrow_bridge
    set: {gate_time: 30 s}
    level: ground
    at: [34, 30]
    triggers:
      - {region: west_end, seats: [npc_0]}
      - {region: east_end, seats: [player_0]}
    cooldown: 4 s
  bakery:
    scenario: queue
    set: {people: 2}
    level: ground
    at: [20, 2]
    triggers:
      - {region: bakery_door, seats: [player_0, player_1], who: person}
      - {region: bakery_door, seats: [npc_0], who: npc}
    cooldown: 10 s
  grocer:
    scenario: queue
    set: {people: 3, close_time: 50 s}
    level: ground
    at: [4, 26]
    triggers:
      - {region: grocer_door, seats: [player_0, player_1, player_2], who: person}
      - {region: grocer_door, seats: [npc_0], who: npc}
    cooldown: 10 s
  post_office:
    scenario: queue
    set: {people: 2}
    level: upper
    at: [20, 2]
    triggers:
      - {region: office_door, seats: [player_0, player_1], who: person}
      - {region: office_door, seats: [npc_0], who: npc}
    cooldown: 10 s

  house:
    scenario: auto_door
    level: ground
    at: [64, 4]                                # the house on the east road: its automatic door faces the street
    triggers:
      - {region: porch, seats: [npc_0]}        # stepping up to the door from the street: you go in
      - {region: hall, seats: [player_0]}      # inside by the door: you are the one coming out
    cooldown: 4 s

# ---------------------------------------------------------------- quests and NPCs (scenarios/town_agents.py)
# A person who joins gets one of these quests; a zone step without an intention is
# played with one drawn from the scenario's prior when the quest is given.
quests:
  parcel:
    text: Take the parcel to the office on the second floor
    steps:
      - {zone: lift_ground, text: "Take the lift up to the second floor"}
      - {zone: lift_upper, intention: exit, goal: any, text: "Get off the lift upstairs"}
      - {zone: post_office, intention: queuing, text: "Hand the parcel in at the post office counter"}
  bread:
    text: Buy bread before the shop closes, then cross the bridge
    steps:
      - {zone: bakery, text: "Buy bread at the bakery before it closes"}
      - {zone: bridge_north, text: "Cross the north bridge to the houses"}
  groceries:
    text: Do the shopping at the grocer, then visit the houses over the south bridge
    steps:
      - {zone: grocer, intention: queuing, text: "Get served at the grocer before it closes"}
      - {zone: bridge_south, text: "Cross the south bridge"}
      - {to: [70, 38], level: ground, text: "Knock at the houses by the south-east corner"}

# NPCs the town drives itself: each walks its routine (looped) around people and plays
# the seat an occurrence casts it into with its kind (comity arena --town --kinds
# replaces the kinds for a study).
npcs:
  courier:
    name: Cora the courier
    kind: pogsmdp
    spawn: homes
    routine:
      - {zone: lift_ground, text: "Ride the lift up"}
      - {zone: lift_upper, intention: exit, goal: any, text: "Get off upstairs"}
      - {zone: post_office, wait: 2 s, text: "Collect the post"}
      - {zone: lift_upper, text: "Ride the lift down"}
      - {zone: lift_ground, intention: exit, goal: any, text: "Get off downstairs"}
  baker:
    name: Bo the baker's boy
    kind: reactive
    spawn: homes
    routine:
      - {zone: bakery, wait: 4 s, text: "Fetch flour from the bakery"}
      - {zone: house, wait: 2 s, text: "Deliver rolls to the house on the east road"}
      - {zone: house, intention: exit, goal: any, text: "Come out of the house"}
      - {to: [70, 20], level: ground, wait: 6 s, text: "Rest by the east road"}
      - {zone: bridge_north, text: "Cross back over the north bridge"}
  ferryman:
    name: Finn the ferryman
    kind: pomdp
    spawn: homes
    routine:
      - {zone: bridge_south, wait: 2 s, text: "Cross the south bridge"}
      - {to: [76, 30], level: ground, wait: 8 s, text: "Check the east moorings"}
      - {zone: bridge_north, wait: 2 s, text: "Cross the north bridge"}
      - {to: [10, 16], level: ground, wait: 8 s, text: "Check the west moorings"}
  grocer_boy:
    name: Gus
    kind: reactive
    spawn: homes
    routine:
      - {zone: grocer, wait: 3 s, text: "Buy apples at the grocer"}
      - {to: [30, 14], level: ground, wait: 10 s, text: "Sit by the bakery"}
  stroller:
    name: Sal
    role: person
    kind: scripted:hesitant
    spawn: homes
    routine:
      - {zone: bakery, intention: browsing, goal: any, text: "Look in at the bakery"}
      - {to: [28, 24], level: ground, wait: 5 s, text: "Stroll to the square"}
      - {zone: bridge_north, intention: wait, text: "Cross the north bridge, letting others go first"}
      - {to: [75, 16], level: ground, wait: 5 s, text: "Stroll by the houses"}
      - {zone: bridge_north, intention: wait, text: "Cross back"}
