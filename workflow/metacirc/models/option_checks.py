"""The option values each model can run with, checked without building the model.

One function per built-in model (``liver_problems``, ...) takes its settled options
(every key present, see :mod:`metacirc.models.options`) and returns one ``(key path,
value, what is allowed)`` per bad value, all at once. A model's catalog line
(:mod:`metacirc.models.catalog`) names its function; the study config is checked with it
at Snakemake's parse time (so ``options: {resection: middle}`` fails ``snakemake -n``), and
:func:`metacirc.models.load_model` calls it through
:func:`metacirc.models.options.settle_options` when it builds a model: one check.

The periodic solver's settings (every model's ``solver`` section) have one check,
:func:`periodic_solver_problems`, which the solver's setting classes
(:class:`metacirc.models.solver.PeriodicOptions`, ``StepRefinement``,
``BalanceContinuation``) run on themselves too.

Light on purpose (no numba, no model module). A key the checks do not know is not checked
here (a model that adds an option adds its rule here); a key path that a model's file no
longer has is skipped.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterator
from typing import Any

#: One bad option value: its dotted key path, the value, and what is allowed.
Problem = tuple[str, Any, str]

#: Where Model 2's Potts shunt may leave the pulmonary circulation (``shunt_origin``).
SHUNT_ORIGINS: tuple[str, ...] = ("left_pa", "main_pa")

#: Liver resections by name; a number in (0, 1) is a fraction of the liver's conductance.
RESECTIONS: tuple[str, ...] = ("right", "left")

#: Model 1's calibrations (``calibration.mode``): all six targets, or the cardiac output only.
CALIBRATION_MODES: tuple[str, ...] = ("six_targets", "cardiac_output")


def is_number(value: Any) -> bool:
    """A finite real number: an int or a float, numpy's included (a bool is not one here)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(
        value
    )


def is_integer(value: Any) -> bool:
    """A number with no fractional part (``60`` or ``60.0``)."""
    return is_number(value) and float(value).is_integer()


class _Checker:
    """Collects the problems of one model's options (key paths dotted, from the root)."""

    def __init__(self, options: dict[str, Any]) -> None:
        self.options = options
        self.problems: list[Problem] = []

    def value(self, path: str) -> tuple[bool, Any]:
        node: Any = self.options
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                return False, None
            node = node[part]
        return True, node

    def keys(self, path: str) -> Iterator[str]:
        found, node = self.value(path)
        if found and isinstance(node, dict):
            yield from (f"{path}.{key}" for key in node)

    def number(self, path: str, rule: Callable[[float], bool], allowed: str,
               integer: bool = False) -> bool:
        """Check one number; True when present and good (so related rules may follow)."""
        found, value = self.value(path)
        if not found:
            return False
        kind = "an integer" if integer else "a number"
        if not (is_integer(value) if integer else is_number(value)) or not rule(value):
            self.problems.append((path, value, f"{kind} {allowed}"))
            return False
        return True

    def rule(self, path: str, ok: bool, allowed: str) -> None:
        found, value = self.value(path)
        if found and not ok:
            self.problems.append((path, value, allowed))


def periodic_solver_problems(options: dict[str, Any], prefix: str = "") -> list[Problem]:
    """The problems of the periodic solver's settings: THE check of them, for every model.

    ``options`` holds the settings under the dotted key path ``prefix`` (``"solver"``: every
    model's options keep them in their ``solver`` section; ``""``: ``options`` is that
    section). The keys are those of :class:`metacirc.models.solver.PeriodicOptions`, a
    model's ``max_steps_per_cycle`` (the cap of its per-sample step choice), and where a
    model refines its step or balances its flows (Model 2) those of
    :class:`~metacirc.models.solver.StepRefinement` (``stiffness_limit``) and
    :class:`~metacirc.models.solver.BalanceContinuation` (``flow_balance_tolerance``); each
    of these classes checks itself with this function. A key that is not there is not
    checked.
    """
    check = _Checker(options)
    p = f"{prefix}." if prefix else ""
    check.number(f"{p}max_cycles", lambda v: v >= 1, ">= 1", integer=True)
    check.number(f"{p}tolerance", lambda v: v > 0, "> 0")
    samples = check.number(f"{p}samples_per_cycle", lambda v: v >= 2, ">= 2", integer=True)
    steps = check.number(f"{p}steps_per_cycle", lambda v: v >= 1, ">= 1", integer=True)
    if samples and steps:
        n_samples = check.value(f"{p}samples_per_cycle")[1]
        n_steps = check.value(f"{p}steps_per_cycle")[1]
        check.rule(f"{p}steps_per_cycle", n_steps % n_samples == 0,
                   f"a multiple of samples_per_cycle ({n_samples})")
    cap = check.number(f"{p}max_steps_per_cycle", lambda v: v >= 1, ">= 1", integer=True)
    if steps and cap:
        n_steps = check.value(f"{p}steps_per_cycle")[1]
        check.rule(f"{p}max_steps_per_cycle", check.value(f"{p}max_steps_per_cycle")[1]
                   >= n_steps, f"at least steps_per_cycle ({n_steps})")
    check.number(f"{p}acceleration_window", lambda v: v >= 0, ">= 0 (0: no acceleration)",
                 integer=True)
    check.number(f"{p}warmup_cycles", lambda v: v >= 0, ">= 0", integer=True)
    check.number(f"{p}stiffness_limit", lambda v: v > 0, "> 0 (rate times step)")
    found, balance = check.value(f"{p}flow_balance_tolerance")
    if found and balance is not None and not (is_number(balance) and balance > 0):
        check.problems.append((f"{p}flow_balance_tolerance", balance,
                               "null (no flow-balance test) or a number > 0"))
    return check.problems


def liver_problems(options: dict[str, Any]) -> list[Problem]:
    """Model 1 (config/models/liver.yaml): resection, vessels, valves, chambers, solver."""
    check = _Checker(options)
    found, resection = check.value("resection")
    if found and resection not in RESECTIONS and not (
        is_number(resection) and 0 < resection < 1
    ):
        check.problems.append(("resection", resection, "right or left (the hepatectomy), or "
                               "a fraction in (0, 1) of the liver's conductance removed"))
    positive = [*check.keys("compliances_ml_per_mmhg"), *check.keys("resistances_mmhg_s_per_ml"),
                "valves.r_min", "valves.r_max", "valves.steepness_per_mmhg"]
    for path in positive:
        check.number(path, lambda v: v > 0, "> 0")
    if all(check.value(k)[0] and is_number(check.value(k)[1])
           for k in ("valves.r_min", "valves.r_max")):
        check.rule("valves.r_min", check.value("valves.r_min")[1] < check.value(
            "valves.r_max")[1], "below valves.r_max")
    for chamber in check.keys("chambers"):
        check.number(f"{chamber}.onset", lambda v: 0 <= v < 1, "in [0, 1) (a fraction of "
                     "the period)")
        check.number(f"{chamber}.v0_ml", lambda v: v >= 0, ">= 0 (mL)")
        durations = [check.number(f"{chamber}.{k}", lambda v: 0 < v <= 1, "in (0, 1] (a "
                                  "fraction of the period)")
                     for k in ("t_contraction", "t_relaxation")]
        if all(durations):
            total = sum(check.value(f"{chamber}.{k}")[1] for k in ("t_contraction",
                                                                   "t_relaxation"))
            check.rule(f"{chamber}.t_relaxation", total <= 1, "at most 1 - t_contraction "
                       "(contraction and relaxation fit in one period)")
    check.number("liver_distensibility_per_mmhg", lambda v: v >= 0, ">= 0 (1/mmHg)")
    found, mode = check.value("calibration.mode")
    if found and mode not in CALIBRATION_MODES:
        check.problems.append(("calibration.mode", mode,
                               f"one of {', '.join(CALIBRATION_MODES)}"))
    # Zero would never converge: a zero tolerance is never met, a zero step never moves.
    check.number("calibration.tolerance", lambda v: v > 0, "> 0 (relative)")
    check.number("calibration.max_step_ml", lambda v: v > 0, "> 0 (mL)")
    check.number("calibration.max_pressure_step_mmhg", lambda v: v > 0, "> 0 (mmHg)")
    check.number("calibration.intrathoracic_pressure_mmhg", lambda v: True, "(mmHg)")
    found, bounds = check.value("calibration.intrathoracic_pressure_range_mmhg")
    if found and not (isinstance(bounds, (list, tuple)) and len(bounds) == 2
                      and all(is_number(b) for b in bounds) and bounds[0] < bounds[1]):
        check.problems.append(("calibration.intrathoracic_pressure_range_mmhg", bounds,
                               "[low, high] in mmHg with low < high"))
    check.problems.extend(periodic_solver_problems(options, "solver"))
    return check.problems


def pah_problems(options: dict[str, Any]) -> list[Problem]:
    """Model 2 (config/models/pah.yaml): the shunt's origin and the periodic solver (its
    step refinement and flow balance included)."""
    check = _Checker(options)
    found, origin = check.value("shunt_origin")
    if found and origin not in SHUNT_ORIGINS:
        check.problems.append(("shunt_origin", origin, f"one of {', '.join(SHUNT_ORIGINS)}"))
    check.problems.extend(periodic_solver_problems(options, "solver"))
    return check.problems


def perfusion_problems(options: dict[str, Any]) -> list[Problem]:
    """Model 3 (config/models/perfusion.yaml): injection, window, transport, numerics."""
    check = _Checker(options)
    rules: dict[str, tuple[Callable[[float], bool], str]] = {
        "dose_mg": (lambda v: v > 0, "> 0 (mg)"),
        "bolus_duration_s": (lambda v: v >= 0, ">= 0 (s)"),
        "window_start_s": (lambda v: v >= 0, ">= 0 (s)"),
        "window_end_s": (lambda v: v > 0, "> 0 (s)"),
        "blood_density_g_cm3": (lambda v: v > 0, "> 0 (g/cm3)"),
        "stenosis_reference_area_cm2": (lambda v: v > 0, "> 0 (cm2)"),
        "stenosis_loss_coefficient": (lambda v: v >= 0, ">= 0"),
        "heart_lung_transit_fraction": (lambda v: 0 < v < 0.9, "in (0, 0.9)"),
        "heart_lung_dispersion": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "fast_pathway_flow_fraction": (lambda v: 0 <= v < 1, "in [0, 1)"),
        "fast_pathway_dispersion": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "slow_pathway_dispersion": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "organ_volume_to_flow_share": (lambda v: 0 < v <= 1, "in (0, 1]"),
        "systolic_fraction": (lambda v: 0 < v <= 1, "in (0, 1]"),
        "organ_flow_pulsatility": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "transform_period_s": (lambda v: v > 0, "> 0 (s)"),
        "transform_step_s": (lambda v: v > 0, "> 0 (s)"),
        "organ_max_step_s": (lambda v: v > 0, "> 0 (s)"),
    }
    good = {path: check.number(path, rule, allowed) for path, (rule, allowed) in rules.items()}
    value = {path: check.value(path)[1] for path in rules}
    if good["window_start_s"] and good["window_end_s"]:
        check.rule("window_start_s", value["window_start_s"] < value["window_end_s"],
                   f"below window_end_s ({value['window_end_s']} s)")
    if good["window_end_s"] and good["transform_period_s"]:
        check.rule("window_end_s", 2 * value["window_end_s"] <= value["transform_period_s"],
                   f"at most half of transform_period_s ({value['transform_period_s']} s)")
    if good["transform_period_s"] and good["transform_step_s"]:
        period, step = value["transform_period_s"], value["transform_step_s"]
        n = round(period / step)
        check.rule("transform_step_s", n >= 8 and abs(n * step - period) <= 1e-9 * period,
                   f"a whole fraction, at most 1/8, of transform_period_s ({period} s)")
    found, passes = check.value("recirculation_passes")
    if found and passes is not None and not (is_integer(passes) and passes >= 0):
        check.problems.append(("recirculation_passes", passes,
                               "null (all passes, closed form) or an integer >= 0"))
    return check.problems
