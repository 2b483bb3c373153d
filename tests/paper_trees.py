"""The paper's PS-wheel source tree (Table 3), built in code so unit tests need no KB files."""

from __future__ import annotations

from localbt.tree import TaskTree, three_layer

WHEEL = TaskTree(
    task="Wheel assembly",
    id="wheel-assembly",
    root=three_layer(
        "Wheel assembly",
        [
            ["Put car at a conveyor", "Lift the car"],
            ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
            ["Insert screws", "Fasten screws", "Leave the conveyor"],
        ],
    ),
)
