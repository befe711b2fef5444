"""Built-in rotor models."""
import numpy as np

CFR_29_563_CAP = 2.0 / 3.0  # rotor lift through the CG at most 2/3 of the weight (14 CFR 29.563)


class ConstantFraction:
    """Thrust = fraction x weight, straight up through the CG (the paper's 67 % lift case).
    params: fraction (default 2/3), weight [N] (given by the caller from the body), and
    allow_above_cap to exceed 2/3."""

    name = "constant-fraction"

    def initialise(self, params: dict) -> None:
        unknown = set(params) - {"fraction", "weight", "allow_above_cap", "up"}
        if unknown:
            raise ValueError(f"rotor constant-fraction: unknown parameter(s) {sorted(unknown)}")
        self.fraction = float(params.get("fraction", CFR_29_563_CAP))
        if not 0.0 <= self.fraction:
            raise ValueError(f"rotor constant-fraction: fraction must be >= 0, got {self.fraction}")
        if self.fraction > CFR_29_563_CAP + 1e-12 and not params.get("allow_above_cap", False):
            raise ValueError(f"rotor constant-fraction: fraction {self.fraction} exceeds the 2/3 of "
                             f"14 CFR 29.563; set allow_above_cap = true to override")
        self.weight = float(params["weight"])
        self.up = np.asarray(params.get("up", (0.0, 0.0, 1.0)), float)

    def step(self, t, dt, state, environment=None):
        return self.fraction * self.weight * self.up, np.zeros(3)


MODELS = {ConstantFraction.name: ConstantFraction}


def make_model(name: str, params: dict):
    if name not in MODELS:
        raise ValueError(f"unknown rotor model {name!r} (available: {', '.join(MODELS)})")
    m = MODELS[name]()
    m.initialise(params)
    return m
