"""Training stage: the type and range of every hyper-parameter a learner accepts, checked
strictly before anything is built: no string read as a bool (`bool("false")` is True), no bool
read as a count, no zero batch or buffer, no γ of 7. A key without a rule here is not accepted:
it would reach a learner (modbot's SAC settings, SB3's PPO constructor) unchecked.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Rule:
    kind: str  # "float", "int", "bool", "layers", "ent_coef", "target_entropy"
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # low itself excluded
    optional: bool = False  # null allowed (the switch off)

    def describe(self) -> str:
        if self.kind in ("float", "int"):
            what = "a number" if self.kind == "float" else "a whole number"
            lo = "" if self.low is None else f"{self.low:g} {'<' if self.low_open else '≤'} x"
            hi = "" if self.high is None else f" ≤ {self.high:g}"
            text = f"{what}, {lo}{hi}" if lo else f"{what}{hi}"
        else:
            text = {"bool": "true or false",
                    "layers": "a list of layer sizes, whole numbers 1-100000",
                    "ent_coef": "a number > 0, or 'auto' or 'auto_<initial value > 0>'",
                    "target_entropy": "'auto' or a number"}[self.kind]
        return text + (", or null (off)" if self.optional else "")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _in_range(rule: Rule, value: float) -> bool:
    if rule.low is not None and (value <= rule.low if rule.low_open else value < rule.low):
        return False
    return rule.high is None or value <= rule.high


def valid(rule: Rule, value: Any) -> bool:
    if value is None:
        return rule.optional
    if rule.kind == "bool":
        return isinstance(value, bool)
    if rule.kind == "int":
        return isinstance(value, int) and not isinstance(value, bool) and _in_range(rule, value)
    if rule.kind == "float":
        return _number(value) and _in_range(rule, value)
    if rule.kind == "layers":
        return (isinstance(value, list) and bool(value) and all(
            isinstance(v, int) and not isinstance(v, bool) and 0 < v <= 100_000 for v in value))
    if rule.kind == "ent_coef":
        if isinstance(value, str):
            match = re.fullmatch(r"auto(?:_(.+))?", value)
            if not match:
                return False
            try:
                return match.group(1) is None or (math.isfinite(float(match.group(1)))
                                                  and float(match.group(1)) > 0)
            except ValueError:
                return False
        return _number(value) and value > 0
    if rule.kind == "target_entropy":
        return value == "auto" or _number(value)
    raise ValueError(f"unknown rule kind {rule.kind}")


# SB3's SAC takes use_sde; modbot's does not (the key stays in the rules so that this, not
# "unknown", is what an SB3 user reads; PPO keeps gSDE).
NO_GSDE = ("hyper-parameter use_sde: modbot's SAC has no state-dependent exploration (gSDE); "
           "leave use_sde out, or use PPO's.")

UNIT = Rule("float", 0.0, 1.0)
RATE = Rule("float", 0.0, 1.0, low_open=True)
COUNT = Rule("int", 1, 10**9)

RULES: dict[str, dict[str, Rule]] = {
    "sac": {
        "net_arch": Rule("layers"), "learning_rate": RATE, "gamma": UNIT, "tau": RATE,
        "batch_size": Rule("int", 1, 10**6), "buffer_size": COUNT, "train_freq": COUNT,
        "gradient_steps": Rule("int", 1, 10**6), "learning_starts": Rule("int", 0, 10**9),
        "ent_coef": Rule("ent_coef"), "target_entropy": Rule("target_entropy"),
        "target_update_interval": COUNT,
        "target_q_clamp": Rule("float", 0.0, None, low_open=True, optional=True),
        "critic_layer_norm": Rule("bool"), "actor_average_tau": Rule("float", 0.0, 1.0, True,
                                                                     optional=True),
        "use_sde": Rule("bool"), "sde_sample_freq": Rule("int", -1, 10**9),
    },
    "ppo": {
        "net_arch": Rule("layers"), "learning_rate": RATE, "n_steps": Rule("int", 2, 10**9),
        "batch_size": Rule("int", 2, 10**6), "n_epochs": Rule("int", 1, 10**4), "gamma": UNIT,
        "gae_lambda": UNIT, "clip_range": Rule("float", 0.0, None, low_open=True),
        "clip_range_vf": Rule("float", 0.0, None, low_open=True, optional=True),
        "normalize_advantage": Rule("bool"), "ent_coef": Rule("float", 0.0, None),
        "vf_coef": Rule("float", 0.0, None), "max_grad_norm": Rule("float", 0.0, None, True),
        "target_kl": Rule("float", 0.0, None, low_open=True, optional=True),
        "use_sde": Rule("bool"), "sde_sample_freq": Rule("int", -1, 10**9),
    },
}
