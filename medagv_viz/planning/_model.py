"""The cost model of the Improved D* paper (eqs. 1-9, §3.2), as plain settings."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from medagv_viz.ward import (
    COST_FORMS,
    HEURISTICS,
    PRESETS,
    THREAT_MODELS,
    TURN_MODELS,
    CostForm,
    Heuristic,
    PlannerDefaults,
    Preset,
    ThreatModel,
    TurnModel,
)


@dataclass(frozen=True)
class CostModel:
    """How a move is priced and which moves exist.

    Every cost is in metres, so that one ward gives one route at any grid resolution:
    edge cost = step_m x (1 + d * J(entered cell)) + turn term, with step_m the step's length
    (resolution, or `diagonal` x resolution) and search key = a * cost-so-far + b * octile
    heuristic in metres (only b / a matters for the order).

    - `d` is dimensionless: a metre travelled through threat J costs d * J metres extra.
    - `c`, "angle" model: metres per radian turned (a 90 degree turn costs c * pi / 2 m);
      the search runs on a heading lattice (cell x 8 arrival headings).
    - `c`, "deviation" model (eq. 4): metres per metre travelled and radian of deviation of
      the move from the bearing to the goal; exact on the plain grid.
    - `threat_margin` and `robot_radius` are in metres, `diagonal` is a ratio (1.41 or
      sqrt 2) to the orthogonal step.
    - `cost_form` "paper": eqs (5)/(9) as printed: the steps cost their length only and
      c * thr(X) + d * J(X) (metres) is added to each node's key f, where thr is the turn
      (or deviation) at X; a from-scratch A* searches it (see `FormSearch`).
    - `heuristic` "euclidean": eq. (6), the key's heuristic is the straight-line distance.
    - `speck_area` (m²): occupied map blobs this small (SLAM speckle) block the AGV but
      radiate no threat; 0 gives every occupied cell a threat margin.
    """

    a: float = 1.0
    b: float = 1.0
    c: float = 0.0
    d: float = 0.0
    diagonal: float = 1.41
    threat: ThreatModel = "decay"
    threat_margin: float = 2.0
    turn: TurnModel = "angle"
    corner_cutting: bool = False
    robot_radius: float = 0.0
    cost_form: CostForm = "edge"
    heuristic: Heuristic = "octile"
    speck_area: float = 0.04

    def __post_init__(self) -> None:
        for name in ("a", "b", "c", "d", "threat_margin", "robot_radius", "speck_area"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"CostModel.{name} must be a finite number >= 0, got {value}")
        if self.a <= 0:
            raise ValueError(f"CostModel.a must be > 0, got {self.a}")
        if not 1.0 <= self.diagonal <= 2.0:
            raise ValueError(f"CostModel.diagonal must lie in [1, 2], got {self.diagonal}")
        if self.threat not in THREAT_MODELS:
            raise ValueError(
                f"CostModel.threat must be one of {THREAT_MODELS}, got {self.threat!r}"
            )
        if self.turn not in TURN_MODELS:
            raise ValueError(f"CostModel.turn must be one of {TURN_MODELS}, got {self.turn!r}")
        if self.cost_form not in COST_FORMS:
            raise ValueError(
                f"CostModel.cost_form must be one of {COST_FORMS}, got {self.cost_form!r}"
            )
        if self.heuristic not in HEURISTICS:
            raise ValueError(
                f"CostModel.heuristic must be one of {HEURISTICS}, got {self.heuristic!r}"
            )

    @property
    def heuristic_weight(self) -> float:
        return self.b / self.a

    @property
    def needs_form_search(self) -> bool:
        """Whether only the from-scratch `FormSearch` prices this model (node terms in f, or a
        Euclidean heuristic, which the incremental kernels do not offer)."""
        return self.cost_form == "paper" or self.heuristic == "euclidean"

    @property
    def uses_lattice(self) -> bool:
        """Whether the search state needs the arrival heading (exact turn-angle costs)."""
        return self.c > 0 and self.turn == "angle"

    @classmethod
    def preset(
        cls, name: Preset, defaults: PlannerDefaults | None = None, robot_radius: float = 0.0
    ) -> CostModel:
        """The model of a named preset, filled from a map's planner defaults.

        "improved" and "astar" share the paper's cost model (turn and threat terms, no corner
        cutting); "traditional" is the D* the paper compares against: all 8 children alike,
        corner cutting allowed, c = d = 0, the octile heuristic unless the defaults ask for
        the Euclidean one (then with sqrt 2 diagonal steps: eq. 6's Euclidean distances).
        """
        defaults = defaults or PlannerDefaults()
        a, b, c, d = defaults.weights
        model = cls(
            a=a,
            b=b,
            c=c,
            d=d,
            diagonal=defaults.diagonal,
            threat=defaults.threat,
            threat_margin=defaults.threat_margin,
            turn=defaults.turn,
            robot_radius=robot_radius,
            cost_form=defaults.cost_form,
        )
        if name == "traditional":
            model = replace(model, c=0.0, d=0.0, corner_cutting=True, cost_form="edge")
            if defaults.heuristic == "euclidean":
                model = replace(model, heuristic="euclidean", diagonal=math.sqrt(2.0))
            return model
        if name in ("improved", "astar"):
            return model
        raise ValueError(f"unknown planner preset {name!r}; expected one of {', '.join(PRESETS)}")
