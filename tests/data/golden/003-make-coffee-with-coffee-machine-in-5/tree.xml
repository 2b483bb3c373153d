<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MakeCoffeeWithCoffeeMachineIn5Phases">
  <BehaviorTree ID="MakeCoffeeWithCoffeeMachineIn5Phases">
    <Sequence name="Make coffee with coffee machine in 5 phases">
      <Sequence name="Phase 1">
        <Sequence name="Fill the water tank with water">
          <DropTheWaterInTheTank name="Drop the water in the tank"/>
          <PushTheWaterIntoTheTank name="Push the water into the tank"/>
          <PullTheWaterOutOfTheTank name="Pull the water out of the tank"/>
          <MoveTheWaterIntoTheTank name="Move the water into the tank"/>
        </Sequence>
        <PlaceAFilterInTheBasket name="Place a filter in the basket"/>
      </Sequence>
      <Sequence name="Phase 2">
        <Sequence name="Add ground coffee to the filter">
          <DropTheCoffeeIntoTheFilter name="Drop the coffee into the filter"/>
          <PushTheFilterInTheCup name="Push the filter in the cup"/>
          <PullTheFilterOutOfTheCup name="Pull the filter out of the cup"/>
          <Fallback name="Rotate the filter to make it easier to remove the coffee from">
            <IfEasierToRemoveTheCoffeeFrom name="if easier to remove the coffee from"/>
            <RotateTheFilterToMakeItEasierToRemoveTheCoffeeFr name="Rotate the filter to make it easier to remove the coffee from"/>
          </Fallback>
        </Sequence>
        <Sequence name="Add milk to the filter">
          <DropTheMilkIntoTheFilter name="Drop the milk into the filter"/>
          <PushTheMilkIntoTheFilter name="Push the milk into the filter"/>
          <PullTheMilkOutOfTheFilter name="Pull the milk out of the filter"/>
          <Fallback name="Rotate the filter to remove the milk from the filter">
            <IfMilkFromFilterRemoved name="if milk from filter removed"/>
            <RotateTheFilterToRemoveTheMilkFromTheFilter name="Rotate the filter to remove the milk from the filter"/>
          </Fallback>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 3">
        <PickUpTheCup name="Pick up the cup"/>
        <Sequence name="Add milk to the coffee">
          <DropTheMilkIntoTheCoffee name="Drop the milk into the coffee"/>
          <PushTheMilkIntoTheCup name="Push the milk into the cup"/>
          <PlaceTheMilkInTheCup name="Place the milk in the cup"/>
          <PullTheMilkOutOfTheCup name="Pull the milk out of the cup"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 4">
        <PlaceTheCupUnderTheSpout name="Place the cup under the spout"/>
        <PressTheStartButton name="Press the start button"/>
      </Sequence>
      <Sequence name="Phase 5">
        <Fallback name="Wait until the brewing ends">
          <IfBrewingEnds name="if brewing ends"/>
          <Sequence name="Wait until the brewing ends">
            <Fallback name="Pull the lever to lift the lid">
              <IfLidLifted name="if lid lifted"/>
              <PullTheLeverToLiftTheLid name="Pull the lever to lift the lid"/>
            </Fallback>
            <PushTheLidDown name="Push the lid down"/>
            <DropTheLid name="Drop the lid"/>
            <PickUpTheLid name="Pick up the lid"/>
          </Sequence>
        </Fallback>
        <Sequence name="Pour the coffee into the cup">
          <PlaceTheCupInTheBasket name="Place the cup in the basket"/>
          <Fallback name="Push the button to start the brewing">
            <IfBrewingStarted name="if brewing started"/>
            <PushTheButtonToStartTheBrewing name="Push the button to start the brewing"/>
          </Fallback>
          <Fallback name="Pull the button to stop the brewing">
            <IfBrewingStopped name="if brewing stopped"/>
            <PullTheButtonToStopTheBrewing name="Pull the button to stop the brewing"/>
          </Fallback>
          <DropTheCupIntoTheWaterTank name="Drop the cup into the water tank"/>
        </Sequence>
      </Sequence>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="DropTheCoffeeIntoTheFilter"/>
    <Action ID="DropTheCupIntoTheWaterTank"/>
    <Action ID="DropTheLid"/>
    <Action ID="DropTheMilkIntoTheCoffee"/>
    <Action ID="DropTheMilkIntoTheFilter"/>
    <Action ID="DropTheWaterInTheTank"/>
    <Action ID="MoveTheWaterIntoTheTank"/>
    <Action ID="PickUpTheCup"/>
    <Action ID="PickUpTheLid"/>
    <Action ID="PlaceAFilterInTheBasket"/>
    <Action ID="PlaceTheCupInTheBasket"/>
    <Action ID="PlaceTheCupUnderTheSpout"/>
    <Action ID="PlaceTheMilkInTheCup"/>
    <Action ID="PressTheStartButton"/>
    <Action ID="PullTheButtonToStopTheBrewing"/>
    <Action ID="PullTheFilterOutOfTheCup"/>
    <Action ID="PullTheLeverToLiftTheLid"/>
    <Action ID="PullTheMilkOutOfTheCup"/>
    <Action ID="PullTheMilkOutOfTheFilter"/>
    <Action ID="PullTheWaterOutOfTheTank"/>
    <Action ID="PushTheButtonToStartTheBrewing"/>
    <Action ID="PushTheFilterInTheCup"/>
    <Action ID="PushTheLidDown"/>
    <Action ID="PushTheMilkIntoTheCup"/>
    <Action ID="PushTheMilkIntoTheFilter"/>
    <Action ID="PushTheWaterIntoTheTank"/>
    <Action ID="RotateTheFilterToMakeItEasierToRemoveTheCoffeeFr"/>
    <Action ID="RotateTheFilterToRemoveTheMilkFromTheFilter"/>
    <Condition ID="IfBrewingEnds"/>
    <Condition ID="IfBrewingStarted"/>
    <Condition ID="IfBrewingStopped"/>
    <Condition ID="IfEasierToRemoveTheCoffeeFrom"/>
    <Condition ID="IfLidLifted"/>
    <Condition ID="IfMilkFromFilterRemoved"/>
  </TreeNodesModel>
</root>
