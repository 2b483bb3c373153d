<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MakeCoffeeWithCoffeeMachineIn5Phases">
  <BehaviorTree ID="MakeCoffeeWithCoffeeMachineIn5Phases">
    <Sequence name="Make coffee with coffee machine in 5 phases">
      <Sequence name="Phase 1">
        <Sequence name="Fill the water tank with water">
          <PlaceTheFilterInTheBasket name="Place the filter in the basket"/>
          <PlaceTheCupUnderTheSpout name="Place the cup under the spout"/>
          <PushTheStartButton name="Push the start button"/>
          <PullTheCupOutOfTheBasket name="Pull the cup out of the basket"/>
        </Sequence>
        <PlaceAFilterInTheBasket name="Place a filter in the basket"/>
      </Sequence>
      <Sequence name="Phase 2">
        <Sequence name="Add ground coffee to the filter">
          <PlaceTheFilterInTheBasket name="Place the filter in the basket"/>
          <PlaceTheCupUnderTheSpout name="Place the cup under the spout"/>
          <PushTheStartButton name="Push the start button"/>
          <Fallback name="Pull the cup to the bottom of the filter">
            <IfReachesBottomOfTheFilter name="if reaches bottom of the filter"/>
            <PullTheCupToTheBottomOfTheFilter name="Pull the cup to the bottom of the filter"/>
          </Fallback>
        </Sequence>
        <Sequence name="Add milk to the filter">
          <PlaceTheFilterInTheBasket name="Place the filter in the basket"/>
          <PlaceTheMilkInTheBasket name="Place the milk in the basket"/>
          <DropTheMilkIntoTheFilter name="Drop the milk into the filter"/>
          <PullTheFilterOutOfTheBasket name="Pull the filter out of the basket"/>
        </Sequence>
      </Sequence>
      <Sequence name="Phase 3">
        <PickUpTheCup name="Pick up the cup"/>
        <Sequence name="Add milk to the coffee">
          <PlaceTheCupUnderTheSpout name="Place the cup under the spout"/>
          <Fallback name="Push the button to start the brewing">
            <IfBrewingStarted name="if brewing started"/>
            <PushTheButtonToStartTheBrewing name="Push the button to start the brewing"/>
          </Fallback>
          <PlaceTheMilkInTheCup name="Place the milk in the cup"/>
          <Fallback name="Pull the button to stop the brewing">
            <IfBrewingStopped name="if brewing stopped"/>
            <PullTheButtonToStopTheBrewing name="Pull the button to stop the brewing"/>
          </Fallback>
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
            <PlaceTheCupUnderTheSpout name="Place the cup under the spout"/>
            <PushTheButton name="Push the button"/>
            <PullTheButton name="Pull the button"/>
            <PlaceTheCupInTheBasket name="Place the cup in the basket"/>
          </Sequence>
        </Fallback>
        <Sequence name="Pour the coffee into the cup">
          <PlaceTheCupInTheBasket name="Place the cup in the basket"/>
          <PlaceTheFilterInTheBasket name="Place the filter in the basket"/>
          <DropTheCoffeeIntoTheFilter name="Drop the coffee into the filter"/>
          <PullTheFilterOutOfTheBasket name="Pull the filter out of the basket"/>
        </Sequence>
      </Sequence>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="DropTheCoffeeIntoTheFilter"/>
    <Action ID="DropTheMilkIntoTheFilter"/>
    <Action ID="PickUpTheCup"/>
    <Action ID="PlaceAFilterInTheBasket"/>
    <Action ID="PlaceTheCupInTheBasket"/>
    <Action ID="PlaceTheCupUnderTheSpout"/>
    <Action ID="PlaceTheFilterInTheBasket"/>
    <Action ID="PlaceTheMilkInTheBasket"/>
    <Action ID="PlaceTheMilkInTheCup"/>
    <Action ID="PressTheStartButton"/>
    <Action ID="PullTheButton"/>
    <Action ID="PullTheButtonToStopTheBrewing"/>
    <Action ID="PullTheCupOutOfTheBasket"/>
    <Action ID="PullTheCupToTheBottomOfTheFilter"/>
    <Action ID="PullTheFilterOutOfTheBasket"/>
    <Action ID="PushTheButton"/>
    <Action ID="PushTheButtonToStartTheBrewing"/>
    <Action ID="PushTheStartButton"/>
    <Condition ID="IfBrewingEnds"/>
    <Condition ID="IfBrewingStarted"/>
    <Condition ID="IfBrewingStopped"/>
    <Condition ID="IfReachesBottomOfTheFilter"/>
  </TreeNodesModel>
</root>
