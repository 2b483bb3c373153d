# The default skill palette: the paper's primitive verbs as parametrized BehaviorTree.CPP nodes.
# Each Action realizes its verbs; each decomposition turns a composite verb into skills bound to
# the step's own object and target (a skill whose port the step cannot fill is left out).
name: default
skills:
  - id: Pick
    verbs: [pick, pick up, grab, grasp]
    phrase: "Pick up the {object}"
    ports: [{name: object, description: "what to pick up"}]
  - id: Drop
    verbs: [drop, release, let go]
    phrase: "Drop the {object}"
    ports: [{name: object, description: "what to let go of"}]
  - id: Place
    verbs: [place, put down, set down, lay]
    phrase: "Place the {object} on the {target}"
    ports:
      - {name: object, description: "what to place"}
      - {name: target, description: "where to place it"}
  - id: Move
    verbs: [move, carry, bring, transport, transfer, navigate, go]
    phrase: "Move the {object} to the {target}"
    ports:
      - {name: object, description: "what to move"}
      - {name: target, description: "where to move it"}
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
  - id: IsAt
    kind: Condition
    verbs: [reaches, at, reached, placed, positioned, inserted, attached, mounted, installed, connected]
    ports:
      - {name: object, description: "what should be there"}
      - {name: target, description: "where it should be"}
  - id: IsHolding
    kind: Condition
    verbs: [held, gripped, grasped, picked]
    ports: [{name: object, description: "what the gripper should hold"}]
  - id: Check
    kind: Condition
    default: true
    ports:
      - {name: object, description: "what the state is about"}
      - {name: state, description: "the state to check, in words"}
decompositions:
  # assembly
  attach: [Pick, Move, Place, Push]
  connect: [Pick, Move, Place, Push]
  insert: [Pick, Move, Place, Push]
  install: [Pick, Move, Place, Push]
  mount: [Pick, Move, Place, Push]
  plug: [Pick, Move, Push]
  plug in: [Pick, Move, Push]
  fasten: [Move, Place, Rotate]
  secure: [Move, Place, Push]
  fix: [Move, Place, Push]
  tighten: [Rotate, Push]
  screw: [Move, Rotate, Push]
  screw in: [Move, Rotate, Push]
  loosen: [Rotate, Pull]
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
  open: [Pick, Pull, Rotate]
  close: [Push, Rotate]
  hold: [Pick]
  flip: [Pick, Rotate, Place]
  # cleaning
  wipe: [Push, Pull]
  clean: [Push, Pull]
  scrub: [Push, Pull]
  sweep: [Push, Pull]
  mop: [Push, Pull]
  dust: [Push, Pull]
  # cooking
  pour: [Pick, Move, Rotate, Place]
  stir: [Pick, Rotate, Drop]
  mix: [Pick, Rotate, Drop]
  add: [Pick, Move, Rotate, Place]
  fill: [Pick, Move, Rotate, Place]
  serve: [Pick, Move, Place]
  flip over: [Pick, Rotate, Place]
