# Semantics for a TreeNodesModel palette, which has no place for them: what each node needs and
# what it changes (docs/construction.md, "Physical checks"). Use this file wherever the XML
# palette is accepted: localbt generate --profile examples/palette-treenodesmodel-semantics.yaml
treenodesmodel: palette-treenodesmodel.xml
capacity: 1
semantics:
  Pick: {requires: [free], effects: [holding(object)]}
  Place: {requires: [holding(object)], effects: ["at(object, target)", "not holding(object)"]}
  MoveArm: {effects: ["at(object, target)"]}
  IsHolding: {requires: [holding(object)]}
