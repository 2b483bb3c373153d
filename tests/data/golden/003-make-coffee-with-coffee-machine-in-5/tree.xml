<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MakeCoffeeWithCoffeeMachineIn5Phases">
  <BehaviorTree ID="MakeCoffeeWithCoffeeMachineIn5Phases">
    <Sequence name="Make coffee with coffee machine in 5 phases">
      <Sequence name="Phase 1">
        <Sequence name="Fill the water tank with water">
          <Pick name="Pick up the water" object="water" pick_location="{water_pick_location}"/>
          <Move name="Move the water to the water tank" object="water" target="water tank"/>
          <Rotate name="Rotate the water" object="water"/>
        </Sequence>
        <Place name="Put the water back at the pick location" object="water" target="{water_pick_location}"/>
        <Pick name="Pick up the filter" object="filter"/>
        <Place name="Place a filter in the basket" object="filter" target="basket"/>
      </Sequence>
      <Sequence name="Phase 2">
        <Sequence name="Add ground coffee to the filter">
          <Pick name="Pick up the ground coffee" object="ground coffee"/>
          <Move name="Move the ground coffee to the filter" object="ground coffee" target="filter"/>
          <Drop name="Drop the ground coffee" object="ground coffee"/>
        </Sequence>
        <Sequence name="Add milk to the filter">
          <Pick name="Pick up the milk" object="milk"/>
          <Move name="Move the milk to the filter" object="milk" target="filter"/>
          <Drop name="Drop the milk" object="milk"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 3">
        <Pick name="Pick up the cup" object="cup" pick_location="{cup_pick_location}"/>
        <Sequence name="Add milk to the coffee">
          <Place name="Put the cup back at the pick location" object="cup" target="{cup_pick_location}"/>
          <Pick name="Pick up the milk" object="milk"/>
          <Move name="Move the milk to the coffee" object="milk" target="coffee"/>
          <Drop name="Drop the milk" object="milk"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 4">
        <Pick name="Pick up the cup" object="cup"/>
        <Place name="Place the cup under the spout" object="cup" target="spout"/>
        <Push name="Press the start button" object="start button"/>
      </Sequence>
      <Sequence name="Phase 5">
        <Fallback name="Wait until the brewing ends">
          <Check name="if brewing ends" object="robot" state="brewing ends"/>
          <Wait name="Wait until the brewing ends" until="the brewing ends"/>
        </Fallback>
        <Sequence name="Pour the coffee into the cup">
          <Pick name="Pick up the coffee" object="coffee"/>
          <Move name="Move the coffee to the cup" object="coffee" target="cup"/>
          <Rotate name="Rotate the coffee" object="coffee"/>
        </Sequence>
      </Sequence>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="Drop">
      <input_port name="object">what to let go of</input_port>
    </Action>
    <Action ID="Move">
      <input_port name="object">what to move</input_port>
      <input_port name="target">where to move it</input_port>
    </Action>
    <Action ID="Pick">
      <input_port name="object">what to pick up</input_port>
      <output_port name="pick_location">where the object was picked up from</output_port>
    </Action>
    <Action ID="Place">
      <input_port name="object">what to place</input_port>
      <input_port name="target" default="its place">where to place it</input_port>
    </Action>
    <Action ID="Push">
      <input_port name="object">what to push</input_port>
    </Action>
    <Action ID="Rotate">
      <input_port name="object">what to rotate</input_port>
    </Action>
    <Action ID="Wait">
      <input_port name="until">what to wait for, in words (an event or a duration)</input_port>
    </Action>
    <Condition ID="Check">
      <input_port name="object">what the state is about</input_port>
      <input_port name="state">the state to check, in words</input_port>
    </Condition>
  </TreeNodesModel>
</root>
