<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="DesktopAssembly">
  <BehaviorTree ID="DesktopAssembly">
    <Sequence name="Desktop assembly">
      <Sequence name="Phase 1">
        <AttachTheCPUToTheMotherboard name="Attach the CPU to the motherboard"/>
        <Sequence name="Connect the CPU fan to the motherboard">
          <PlaceTheCPUOnTheMotherboard name="Place the CPU on the motherboard"/>
          <Fallback name="Pull the CPU fan to the motherboard">
            <IfReachesMotherboard name="if reaches motherboard"/>
            <PullTheCPUFanToTheMotherboard name="Pull the CPU fan to the motherboard"/>
          </Fallback>
          <PickUpTheCPUFanAndPlaceItOnTheMotherboard name="Pick up the CPU fan and place it on the motherboard"/>
          <Fallback name="Drop the CPU fan to the motherboard and place it on theCPU">
            <IfReachesMotherboardAndPlaceItOnTheCPU name="if reaches motherboard and place it on theCPU"/>
            <DropTheCPUFanToTheMotherboardAndPlaceItOnTheCPU name="Drop the CPU fan to the motherboard and place it on theCPU"/>
          </Fallback>
        </Sequence>
        <SecureTheCPUWithScrews name="Secure the CPU with screws"/>
      </Sequence>
      <Sequence name="Phase 2">
        <Sequence name="Connect the RAM to the motherboard">
          <PlaceTheCPUOnTheMotherboard name="Place the CPU on the motherboard"/>
          <PlaceTheRAMOnTheMotherboard name="Place the RAM on the motherboard"/>
          <PlaceTheGraphicsCardOnTheMotherboard name="Place the graphics card on the motherboard"/>
          <PlaceTheHardDriveOnTheMotherboard name="Place the hard drive on the motherboard"/>
        </Sequence>
        <SecureTheRAMWithScrews name="Secure the RAM with screws"/>
        <Sequence name="Connect the graphics card to the motherboard">
          <PlaceTheGraphicsCardInTheMotherboard name="Place the graphics card in the motherboard"/>
          <PlaceTheCPUInTheMotherboard name="Place the CPU in the motherboard"/>
          <PlaceTheHardDriveInTheMotherboard name="Place the hard drive in the motherboard"/>
          <PlaceTheRAMInTheMotherboard name="Place the RAM in the motherboard"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 3">
        <Sequence name="Connect the hard drive to the motherboard">
          <PlaceTheHardDriveInTheMotherboard name="Place the hard drive in the motherboard"/>
          <Fallback name="Pull the hard drive to the left">
            <IfReachesLeft name="if reaches left"/>
            <PullTheHardDriveToTheLeft name="Pull the hard drive to the left"/>
          </Fallback>
          <Fallback name="Push the hard drive to the right">
            <IfReachesRight name="if reaches right"/>
            <PushTheHardDriveToTheRight name="Push the hard drive to the right"/>
          </Fallback>
          <PlaceTheHardDriveInTheRightPosition name="Place the hard drive in the right position"/>
        </Sequence>
        <SecureTheHardDriveWithScrews name="Secure the hard drive with screws"/>
        <Sequence name="Install the hard drive on the motherboard">
          <PlaceTheHardDriveOnTheMotherboard name="Place the hard drive on the motherboard"/>
          <PlaceTheCPUOnTheMotherboard name="Place the CPU on the motherboard"/>
          <PlaceTheRAMOnTheMotherboard name="Place the RAM on the motherboard"/>
          <PlaceTheGraphicsCardOnTheMotherboard name="Place the graphics card on the motherboard"/>
        </Sequence>
      </Sequence>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="AttachTheCPUToTheMotherboard"/>
    <Action ID="DropTheCPUFanToTheMotherboardAndPlaceItOnTheCPU"/>
    <Action ID="PickUpTheCPUFanAndPlaceItOnTheMotherboard"/>
    <Action ID="PlaceTheCPUInTheMotherboard"/>
    <Action ID="PlaceTheCPUOnTheMotherboard"/>
    <Action ID="PlaceTheGraphicsCardInTheMotherboard"/>
    <Action ID="PlaceTheGraphicsCardOnTheMotherboard"/>
    <Action ID="PlaceTheHardDriveInTheMotherboard"/>
    <Action ID="PlaceTheHardDriveInTheRightPosition"/>
    <Action ID="PlaceTheHardDriveOnTheMotherboard"/>
    <Action ID="PlaceTheRAMInTheMotherboard"/>
    <Action ID="PlaceTheRAMOnTheMotherboard"/>
    <Action ID="PullTheCPUFanToTheMotherboard"/>
    <Action ID="PullTheHardDriveToTheLeft"/>
    <Action ID="PushTheHardDriveToTheRight"/>
    <Action ID="SecureTheCPUWithScrews"/>
    <Action ID="SecureTheHardDriveWithScrews"/>
    <Action ID="SecureTheRAMWithScrews"/>
    <Condition ID="IfReachesLeft"/>
    <Condition ID="IfReachesMotherboard"/>
    <Condition ID="IfReachesMotherboardAndPlaceItOnTheCPU"/>
    <Condition ID="IfReachesRight"/>
  </TreeNodesModel>
</root>
