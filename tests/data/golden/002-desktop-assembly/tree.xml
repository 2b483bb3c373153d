<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="DesktopAssembly">
  <BehaviorTree ID="DesktopAssembly">
    <Sequence name="Desktop assembly">
      <Sequence name="Phase 1">
        <Sequence name="Attach the CPU to the motherboard">
          <Pick name="Pick up the CPU" object="CPU"/>
          <Move name="Move the CPU to the motherboard" object="CPU" target="motherboard"/>
          <Place name="Place the CPU on the motherboard" object="CPU" target="motherboard"/>
          <Push name="Push the CPU" object="CPU"/>
        </Sequence>
        <Sequence name="Connect the CPU fan to the motherboard">
          <Pick name="Pick up the CPU fan" object="CPU fan"/>
          <Move name="Move the CPU fan to the motherboard" object="CPU fan" target="motherboard"/>
          <Place name="Place the CPU fan on the motherboard" object="CPU fan" target="motherboard"/>
          <Push name="Push the CPU fan" object="CPU fan"/>
        </Sequence>
        <Sequence name="Secure the CPU with screws">
          <Push name="Push the CPU" object="CPU"/>
          <Pick name="Pick up the screws" object="screws" pick_location="{screws_pick_location}"/>
          <Move name="Move the screws to the CPU" object="screws" target="CPU"/>
          <Rotate name="Rotate the screws" object="screws"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 2">
        <Sequence name="Connect the RAM to the motherboard">
          <Place name="Put the screws back at the pick location" object="screws" target="{screws_pick_location}"/>
          <Pick name="Pick up the RAM" object="RAM"/>
          <Move name="Move the RAM to the motherboard" object="RAM" target="motherboard"/>
          <Place name="Place the RAM on the motherboard" object="RAM" target="motherboard"/>
          <Push name="Push the RAM" object="RAM"/>
        </Sequence>
        <Sequence name="Secure the RAM with screws">
          <Push name="Push the RAM" object="RAM"/>
          <Pick name="Pick up the screws" object="screws" pick_location="{screws_pick_location}"/>
          <Move name="Move the screws to the RAM" object="screws" target="RAM"/>
          <Rotate name="Rotate the screws" object="screws"/>
        </Sequence>
        <Sequence name="Connect the graphics card to the motherboard">
          <Place name="Put the screws back at the pick location" object="screws" target="{screws_pick_location}"/>
          <Pick name="Pick up the graphics card" object="graphics card"/>
          <Move name="Move the graphics card to the motherboard" object="graphics card" target="motherboard"/>
          <Place name="Place the graphics card on the motherboard" object="graphics card" target="motherboard"/>
          <Push name="Push the graphics card" object="graphics card"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 3">
        <Sequence name="Connect the hard drive to the motherboard">
          <Pick name="Pick up the hard drive" object="hard drive"/>
          <Move name="Move the hard drive to the motherboard" object="hard drive" target="motherboard"/>
          <Place name="Place the hard drive on the motherboard" object="hard drive" target="motherboard"/>
          <Push name="Push the hard drive" object="hard drive"/>
        </Sequence>
        <Sequence name="Secure the hard drive with screws">
          <Push name="Push the hard drive" object="hard drive"/>
          <Pick name="Pick up the screws" object="screws"/>
          <Move name="Move the screws to the hard drive" object="screws" target="hard drive"/>
          <Rotate name="Rotate the screws" object="screws"/>
        </Sequence>
      </Sequence>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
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
  </TreeNodesModel>
</root>
