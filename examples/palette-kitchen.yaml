# A kitchen robot: grasping, pouring, stirring and placing. Its Place sets a thing down but keeps
# hold of it until Release (a pan's handle), unlike the default palette's Place.
name: kitchen
capacity: 1
skills:
  - id: Grasp
    verbs: [grasp, grab, pick, pick up, take, hold]
    phrase: "Grasp the {object}"
    ports: [{name: object, description: "utensil, container or ingredient"}]
    requires: [free]
    effects: [holding(object)]
  - id: Place
    verbs: [place, put, put down, set down, set]
    phrase: "Place the {object} on the {target}"
    ports:
      - {name: object, description: "what is in the hand"}
      - {name: target, description: "counter, stove, plate, ..."}
    requires: [holding(object)]
    effects: ["at(object, target)"]
  - id: Pour
    verbs: [pour, add, fill]
    phrase: "Pour the {object} into the {target}"
    ports:
      - {name: object, description: "liquid or ingredient"}
      - {name: target, description: "container to pour into"}
  - id: Stir
    verbs: [stir, mix, whisk, beat]
    phrase: "Stir the {object}"
    ports: [{name: object, description: "what to stir"}]
  - id: Wipe
    verbs: [wipe, clean, scrub]
    phrase: "Wipe the {object}"
    ports: [{name: object, description: "surface to clean"}]
  - id: Release
    verbs: [release, drop, let go]
    phrase: "Release the {object}"
    ports: [{name: object, description: "what is in the hand"}]
    requires: [holding(object)]
    effects: [not holding(object)]
  - id: IsAt
    kind: Condition
    verbs: [reaches, at, placed]
    ports:
      - {name: object, description: "object"}
      - {name: target, description: "place"}
    requires: ["at(object, target)"]
  - id: Check
    kind: Condition
    default: true
    ports:
      - {name: object, description: "what the state is about"}
      - {name: state, description: "the state, in words (boiled, mixed, ...)"}
decompositions:
  serve: [Grasp, Place, Release]
  transfer: [Grasp, Pour, Place]
  season: [Grasp, Pour, Place]
