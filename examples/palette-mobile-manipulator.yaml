# A mobile manipulator with navigation: base, arm, gripper and door opening.
# Use: localbt generate "Fetch a cup from the kitchen" --profile examples/palette-mobile-manipulator.yaml
name: mobile-manipulator
skills:
  - id: NavigateTo
    verbs: [navigate, go, drive, move, travel, walk, return]
    phrase: "Navigate to the {goal}"
    ports: [{name: goal, description: "a named place on the map"}]
  - id: Pick
    verbs: [pick, pick up, grab, grasp, take]
    phrase: "Pick up the {object}"
    ports: [{name: object, description: "object to grasp"}]
  - id: Place
    verbs: [place, put, put down, set down, drop]
    phrase: "Place the {object} on the {target}"
    ports:
      - {name: object, description: "object in the gripper"}
      - {name: target, description: "surface or container"}
  - id: OpenDoor
    verbs: [open, unlock]
    phrase: "Open the {object}"
    ports: [{name: object, description: "door, drawer or cabinet"}]
  - id: CloseDoor
    verbs: [close, shut, lock]
    phrase: "Close the {object}"
    ports: [{name: object, description: "door, drawer or cabinet"}]
  - id: Push
    verbs: [push, press]
    phrase: "Push the {object}"
    ports: [{name: object, description: "button or object to push"}]
  - id: IsAt
    kind: Condition
    verbs: [reaches, at, reached]
    ports:
      - {name: object, description: "robot or object"}
      - {name: target, description: "place"}
  - id: IsHolding
    kind: Condition
    verbs: [held, holding, gripped, grasped]
    ports: [{name: object, description: "object in the gripper"}]
  - id: Check
    kind: Condition
    default: true
    ports:
      - {name: object, description: "what the state is about"}
      - {name: state, description: "the state, in words"}
decompositions:
  fetch: [Pick, Place]
  bring: [Pick, Place]
  deliver: [Pick, Place]
  put: [Pick, Place]
  load: [Pick, Place]
  unload: [Pick, Place]
