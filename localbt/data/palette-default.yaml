# The default skill palette: the paper's primitive verbs as parametrized BehaviorTree.CPP nodes.
# Each Action realizes its verbs; each decomposition turns a composite verb into skills bound to
# the step's own object and target (a skill whose port the step cannot fill is left out).
# requires/effects: what a skill needs and what it changes over a small symbolic world (what the
# gripper holds, at most 'capacity' objects, and where an object is); `localbt validate --plan`
# checks a tree against them, generate repairs it (docs/construction.md, "Physical checks").
name: default
capacity: 1
skills:
  - id: Pick
    verbs: [pick, pick up, grab, grasp]
    phrase: "Pick up the {object}"
    ports:
      - {name: object, description: "what to pick up"}
      # Written by the robot; repair remaps it to {<object>_pick_location} on a Pick whose
      # object it later puts back, and the inserted Place reads that key as its target.
      - {name: pick_location, direction: out, description: "where the object was picked up from"}
    requires: [free]
    effects: [holding(object)]
  - id: Drop
    verbs: [drop, release, let go]
    phrase: "Drop the {object}"
    ports: [{name: object, description: "what to let go of"}]
    requires: [holding(object)]
    effects: [not holding(object)]
  - id: Place
    verbs: [place, put down, set down, lay]
    phrase: "Place the {object} on the {target}"
    ports:
      - {name: object, description: "what to place"}
      - {name: target, description: "where to place it", default: "its place"}
    requires: [holding(object)]
    effects: ["at(object, target)", "not holding(object)"]
  - id: Move
    verbs: [move, carry, bring, transport, transfer, navigate, go]
    phrase: "Move the {object} to the {target}"
    ports:
      - {name: object, description: "what to move"}
      - {name: target, description: "where to move it"}
    effects: ["at(object, target)"]
  - id: Push
    verbs: [push, press, push in, slide]
    phrase: "Push the {object}"
    ports: [{name: object, description: "what to push"}]
  - id: Pull
    verbs: [pull, drag, pull out]
    phrase: "Pull the {object}"
    ports: [{name: object, description: "what to pull"}]
  - id: Rotate
    verbs: [rotate, turn, twist, spin]
    phrase: "Rotate the {object}"
    ports: [{name: object, description: "what to rotate"}]
  - id: Wait
    verbs: [wait, wait for, wait until]
    phrase: "Wait until {until}"
    ports: [{name: until, description: "what to wait for, in words (an event or a duration)"}]
  - id: IsAt
    kind: Condition
    verbs: [reaches, at, reached, placed, positioned, inserted, attached, mounted, installed, connected]
    ports:
      - {name: object, description: "what should be there"}
      - {name: target, description: "where it should be"}
    requires: ["at(object, target)"]
  - id: IsHolding
    kind: Condition
    verbs: [held, gripped, grasped, picked]
    ports: [{name: object, description: "what the gripper should hold"}]
    requires: [holding(object)]
  - id: Check
    kind: Condition
    default: true
    ports:
      - {name: object, description: "what the state is about"}
      - {name: state, description: "the state to check, in words"}
decompositions:
  # A part is a skill ID, or a skill with the roles that fill its ports: the step's object,
  # target (where the object goes) or tool ("with screws"), or a 'quoted' value. Alternatives
  # are tried in order ("tool|'cloth'": the step's tool, else a cloth). A part whose ports stay
  # empty is left out, so "Secure the CPU" is pressed in place and "Secure the CPU with screws"
  # also drives the screws.
  # assembly
  attach: [Pick, Move, Place, Push]
  connect: [Pick, Move, Place, Push]
  insert: [Pick, Move, Place, Push]
  install: [Pick, Move, Place, Push]
  mount: [Pick, Move, Place, Push]
  plug: [Pick, Move, Push]
  plug in: [Pick, Move, Push]
  fasten: &drive [Push, "Pick(object=tool)", "Move(object=tool, target=object)", "Rotate(object=tool)"]
  secure: *drive
  fix: *drive
  tighten: ["Pick(object=tool)", "Move(object=tool, target=object)", "Rotate(object=tool|object)"]
  screw: [Pick, Move, Rotate]
  screw in: [Pick, Move, Rotate]
  loosen: ["Pick(object=tool)", "Move(object=tool, target=object)", "Rotate(object=tool|object)", "Pull(object=object)"]
  unscrew: [Rotate, Pull, Pick]
  remove: [Pick, Pull, Drop]
  detach: [Pick, Pull, Drop]
  disconnect: [Pick, Pull, Drop]
  align: [Pick, Move, Rotate, Place]
  # handling
  put: [Pick, Move, Place]
  take: [Pick, Move, Place]
  lift: [Pick, Move]
  position: [Pick, Move, Place]
  set: [Pick, Move, Place]
  load: [Pick, Move, Place]
  unload: [Pick, Move, Place, Drop]
  stack: [Pick, Move, Place]
  hang: [Pick, Move, Place]
  store: [Pick, Move, Place]
  open: [Pull]
  close: [Push]
  hold: [Pick]
  flip: [Pick, Rotate, Place]
  # cleaning: the tool moves over the surface, the surface itself is never picked up or pushed
  wipe: &wipe ["Pick(object=tool|'cloth')", "Move(object=tool|'cloth', target=object)", "Push(object=tool|'cloth')", "Pull(object=tool|'cloth')", "Drop(object=tool|'cloth')"]
  clean: *wipe
  dust: ["Pick(object=tool|'duster')", "Move(object=tool|'duster', target=object)", "Push(object=tool|'duster')", "Pull(object=tool|'duster')", "Drop(object=tool|'duster')"]
  scrub: ["Pick(object=tool|'brush')", "Move(object=tool|'brush', target=object)", "Push(object=tool|'brush')", "Pull(object=tool|'brush')", "Drop(object=tool|'brush')"]
  sweep: ["Pick(object=tool|'broom')", "Move(object=tool|'broom', target=object)", "Push(object=tool|'broom')", "Pull(object=tool|'broom')", "Drop(object=tool|'broom')"]
  mop: ["Pick(object=tool|'mop')", "Move(object=tool|'mop', target=object)", "Push(object=tool|'mop')", "Pull(object=tool|'mop')", "Drop(object=tool|'mop')"]
  # cooking
  pour: [Pick, Move, Rotate]
  stir: &stir ["Pick(object=tool|'spoon')", "Move(object=tool|'spoon', target=object)", "Rotate(object=tool|'spoon')", "Drop(object=tool|'spoon')"]
  mix: *stir
  add: [Pick, Move, Drop]
  fill: ["Pick(object=tool)", "Move(object=tool, target=object)", "Rotate(object=tool)"]
  serve: [Pick, Move, Place]
  flip over: [Pick, Rotate, Place]
