"""The toy user model (toy.yaml) as a Model subclass, and a class that is not one."""

from __future__ import annotations

import numpy as np
from metacirc.models.base import Model, SimulationResult, ok_status


class ToyModel(Model):
    """The toy model as a Model subclass (it reads the space's option ``offset``)."""

    name = "toy"

    def _simulate(self, values: dict[str, np.ndarray]) -> SimulationResult:
        a, b, c = values["a"], values["b"], values["c"]
        status, reason = ok_status(a.size)
        offset = float(self.options["offset"])
        return SimulationResult(
            {"y": a + b * c + offset, "z": a * b, "s": np.column_stack([a, b, c])},
            status, reason,
        )


class NotAModel:
    pass
