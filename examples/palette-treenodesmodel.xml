<?xml version="1.0" encoding="UTF-8"?>
<!-- What BT::writeTreeNodesModelXML(factory) writes for a small arm: usable as a palette. -->
<root BTCPP_format="4">
  <TreeNodesModel>
    <Action ID="Pick">
      <input_port name="object">object to grasp</input_port>
    </Action>
    <Action ID="Place">
      <input_port name="object">object in the gripper</input_port>
      <input_port name="target" default="tray">where to put it</input_port>
    </Action>
    <Action ID="MoveArm">
      <input_port name="object">what to move</input_port>
      <input_port name="target">pose to reach</input_port>
      <output_port name="reached">pose actually reached</output_port>
    </Action>
    <Condition ID="IsHolding">
      <input_port name="object">object expected in the gripper</input_port>
    </Condition>
  </TreeNodesModel>
</root>
