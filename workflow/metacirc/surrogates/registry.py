"""The one list of metamodel methods: each method module registers its class here.

A *method* is a surrogate class plus its settings (each with a type, an allowed range, a
default and a description) and what it can serve: the model's scalar outputs or its
signal (``targets``), gradient-based inverse problems and UQ (``differentiable``), and
Sobol' indices read from its coefficients (``analytic_sobol``). A *preset* is a second
name for a class with other defaults (``nn_paper`` is the ``nn`` class with the paper's
64-32-32 ReLU network). The config check, the sweep, the rules and the plots read the
methods, their capabilities and their settings from here, never a method's name; the
schema's lists of allowed methods are filled in from :func:`method_names`
(:func:`metacirc.study.schema.study_schema`). A *role* (:data:`ROLES`) says which swept method
serves an application (the UQ, the inverse check, the posterior's emulator, the signal),
in order of preference: the rules' helpers and the study checks both ask
:func:`role_method`.
"""

from __future__ import annotations

import importlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from metacirc.surrogates.base import SPEC_FILE, TIMING_FILE, InputBound, Surrogate
from metacirc.surrogates.files import reading

TARGETS = ("scalars", "signal")


@dataclass(frozen=True)
class Setting:
    """One setting of a method: its type, allowed values and what it does.

    ``kind``: ``"int"``, ``"number"``, ``"bool"``, ``"choice"`` (one of ``choices``),
    ``"int_list"`` or ``"number_list"`` (non-empty lists, every item in range).
    ``low`` / ``high`` bound a number (or every list item); ``low_open`` / ``high_open``
    exclude the bound itself. ``nullable``: ``null`` is allowed too (no cap).
    """

    kind: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    nullable: bool = False

    def allowed(self) -> str:
        """What the setting allows, in words (``an integer >= 1``)."""
        if self.kind == "bool":
            text = "true or false"
        elif self.kind == "choice":
            text = "one of " + ", ".join(self.choices)
        else:
            noun = {"int": "an integer", "number": "a number",
                    "int_list": "a non-empty list of integers",
                    "number_list": "a non-empty list of numbers"}[self.kind]
            text = noun + self._range_text(" each" if self.kind.endswith("_list") else "")
        return text + (", or null" if self.nullable else "")

    def _range_text(self, each: str) -> str:
        if self.low is not None and self.high is not None:
            left = "(" if self.low_open else "["
            right = ")" if self.high_open else "]"
            return f"{each} in {left}{self.low:g}, {self.high:g}{right}"
        if self.low is not None:
            return f"{each} {'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{each} {'<' if self.high_open else '<='} {self.high:g}"
        return ""

    def problem(self, value: Any) -> str | None:
        """``None`` if ``value`` is allowed, else why not (without the setting's name)."""
        if value is None:
            return None if self.nullable else f"null is not allowed; allowed: {self.allowed()}"
        bad = f"{value!r} is not allowed; allowed: {self.allowed()}"
        if self.kind == "bool":
            return None if isinstance(value, bool) else bad
        if self.kind == "choice":
            return None if isinstance(value, str) and value in self.choices else bad
        if self.kind in ("int", "number"):
            return None if self._number_ok(value, self.kind == "int") else bad
        items_int = self.kind == "int_list"
        if not isinstance(value, list | tuple) or not value:
            return bad
        return None if all(self._number_ok(v, items_int) for v in value) else bad

    def _number_ok(self, value: Any, integer: bool) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if integer and not (isinstance(value, int) or float(value).is_integer()):
            return False
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return not (
            self.high is not None and (value > self.high or (self.high_open and value == self.high))
        )


@dataclass(frozen=True)
class Method:
    """A registered method: its class (module and name), settings, and what it serves.

    ``targets`` is ``"scalars"`` (the model's scalar outputs) or ``"signal"`` (the columns
    of the model's signal output, an output of size > 1 such as Model 3's 200-sample
    concentration). ``differentiable``: it gives a TensorFlow forward map of physical
    inputs (``tensorflow_forward``), so it serves gradient-based inverse problems and the
    UQ built on them. ``analytic_sobol``: its Sobol' indices come from its coefficients
    (``chaos_results``) instead of a sampled design. ``predicts_std``: it gives a
    predictive standard deviation (``predict_std``), so it serves the coverage check and
    UQ with emulator uncertainty. ``settings`` says the type and range of every setting,
    ``defaults`` its value in the study's default.
    """

    name: str
    module: str
    class_name: str
    defaults: Mapping[str, Any] = field(default_factory=dict)
    targets: str = "scalars"
    label: str = ""
    differentiable: bool = False
    analytic_sobol: bool = False
    settings: Mapping[str, Setting] = field(default_factory=dict)
    predicts_std: bool = False

    def __post_init__(self) -> None:
        if self.targets not in TARGETS:
            raise ValueError(f"method {self.name!r}: targets must be one of {TARGETS}")
        if set(self.defaults) != set(self.settings):
            raise ValueError(
                f"method {self.name!r}: defaults {sorted(self.defaults)} and settings "
                f"{sorted(self.settings)} must name the same settings"
            )
        for key, value in self.defaults.items():
            problem = self.settings[key].problem(value)
            if problem:
                raise ValueError(f"method {self.name!r}: default of {key}: {problem}")


#: Method name -> Method. Modules load lazily, so a PCE sweep never imports TensorFlow.
METHODS: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add ``method`` to :data:`METHODS` (a name registered twice is an error)."""
    if method.name in METHODS:
        raise ValueError(f"surrogate method {method.name!r} registered twice")
    METHODS[method.name] = method
    return method


def method_names() -> list[str]:
    """The registered method names, in registration order (the schema's allowed values)."""
    return list(METHODS)


def _known(name: str) -> Method:
    if name not in METHODS:
        raise ValueError(f"unknown surrogate method {name!r}; allowed methods are {method_names()}")
    return METHODS[name]


def methods_serving(
    methods: Sequence[str],
    *,
    targets: str | None = None,
    differentiable: bool | None = None,
    analytic_sobol: bool | None = None,
    predicts_std: bool | None = None,
) -> list[str]:
    """The methods of ``methods`` (in their order) with the capabilities asked for;
    ``None`` leaves a capability open. An unknown method name is an error."""
    if targets is not None and targets not in TARGETS:
        raise ValueError(f"targets must be one of {TARGETS}, got {targets!r}")
    chosen = []
    for name in methods:
        method = _known(name)
        if targets is not None and method.targets != targets:
            continue
        if differentiable is not None and method.differentiable != differentiable:
            continue
        if analytic_sobol is not None and method.analytic_sobol != analytic_sobol:
            continue
        if predicts_std is not None and method.predicts_std != predicts_std:
            continue
        chosen.append(name)
    return chosen


@dataclass(frozen=True)
class Role:
    """Which swept method serves one application, in order of preference.

    ``prefer``: methods chosen first, in this order, where swept; then, for each
    capability set of ``serving`` in turn (keywords of :func:`methods_serving`), the
    first swept method that has it. Nothing swept that fits: no method (the application
    does not run, or the caller falls back to another role).
    """

    description: str
    prefer: tuple[str, ...] = ()
    serving: tuple[Mapping[str, Any], ...] = ()

    def candidates(self) -> list[str]:
        """Every registered method that can serve the role, in the role's order."""
        return self.order(method_names())

    def order(self, methods: Sequence[str]) -> list[str]:
        """The methods of ``methods`` that serve the role, the preferred one first."""
        chosen = [name for name in self.prefer if name in methods]
        for capabilities in self.serving:
            chosen += [m for m in methods_serving(methods, **capabilities) if m not in chosen]
        return chosen


#: Role -> which method serves it. The rules (``workflow/rules/common.smk``) and the study
#: checks (:mod:`metacirc.study.checks`) read the choice from here, never a method's name.
ROLES: dict[str, Role] = {
    "uq": Role("the patient UQ's metamodel of each entry (and the posterior's without "
               "emulator variance): the default network where swept, else the first "
               "differentiable scalar method",
               prefer=("nn",), serving=({"targets": "scalars", "differentiable": True},)),
    "emulator_variance": Role("the posterior's emulator with its own predictive variance: "
                              "the NN ensemble (else the UQ's metamodel)",
                              prefer=("nn_ensemble",)),
    "ensemble_sobol": Role("the ensemble Sobol' study's metamodel (its members' indices)",
                           prefer=("nn_ensemble",)),
    "inverse_scalars": Role("the inverse check's metamodel of a model without a signal",
                            serving=({"targets": "scalars", "differentiable": True},)),
    "inverse_signal": Role("the inverse check's metamodel of a model with a signal",
                           serving=({"targets": "signal", "differentiable": True},)),
    "signal": Role("the signal metamodel of the assessment and the Sobol' study: the first "
                   "differentiable signal method, else any signal method",
                   serving=({"targets": "signal", "differentiable": True},
                            {"targets": "signal"})),
}


def role_method(role: str, methods: Sequence[str]) -> str | None:
    """The method of ``methods`` (an entry's swept methods) that serves ``role`` (a key
    of :data:`ROLES`), or ``None`` where none does."""
    if role not in ROLES:
        raise ValueError(f"unknown method role {role!r}; roles are {sorted(ROLES)}")
    return next(iter(ROLES[role].order(methods)), None)


def methods_for(space: Any, methods: Sequence[str]) -> list[str]:
    """The methods of ``methods`` that apply to the model of parameter space ``space``:
    scalar methods where it has scalar outputs, signal methods where it has a signal
    (an output of size > 1)."""
    has_signal = any(o.size > 1 for o in space.outputs)
    has_scalars = any(o.size == 1 for o in space.outputs)
    serves = {"signal": has_signal, "scalars": has_scalars}
    return [name for name in methods if serves[_known(name).targets]]


def setting_problems(method: str, overrides: Mapping[str, Any] | None) -> list[str]:
    """Every problem of ``overrides`` of method ``method``'s settings, one line each
    naming the setting, the value and what is allowed (empty: all allowed)."""
    spec = _known(method).settings
    problems = []
    for key, value in (overrides or {}).items():
        if key not in spec:
            problems.append(
                f"{key}: unknown setting of method {method!r}; allowed settings are {sorted(spec)}"
            )
            continue
        problem = spec[key].problem(value)
        if problem:
            problems.append(f"{key}: {problem}")
    return problems


def setting_docs(method: str) -> list[dict[str, str]]:
    """One row per setting of ``method``: ``setting``, ``type`` (what is allowed),
    ``default`` (JSON) and ``description``, for the generated config documentation."""
    entry = _known(method)
    return [
        {
            "setting": key,
            "type": setting.allowed(),
            "default": json.dumps(entry.defaults[key]),
            "description": setting.description,
        }
        for key, setting in entry.settings.items()
    ]


def surrogate_class(name: str) -> type[Surrogate]:
    """The surrogate class of method or class name ``name``."""
    for method in METHODS.values():
        if name in (method.name, method.class_name):
            module = importlib.import_module(method.module)
            return getattr(module, method.class_name)
    raise ValueError(f"unknown surrogate method {name!r}; allowed methods are {method_names()}")


def method_settings(name: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Defaults of method ``name`` updated by ``overrides``; a problem is an error that
    lists every bad setting (see :func:`setting_problems`)."""
    defaults = dict(_known(name).defaults)
    problems = setting_problems(name, overrides)
    if problems:
        raise ValueError(f"surrogate method {name!r}: " + "; ".join(problems))
    return {**defaults, **(overrides or {})}


def build_surrogate(
    name: str,
    inputs: Sequence[Any],
    outputs: Sequence[str],
    overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    threads: int = 1,
) -> Surrogate:
    """A new, unfitted surrogate of method ``name`` with its settings and ``overrides``.

    For a signal method, ``outputs`` are the columns of one signal (learnt together)."""
    settings = method_settings(name, overrides)
    cls = surrogate_class(name)
    surrogate = cls(inputs, outputs, settings, seed, threads,
                    signal=METHODS[name].targets == "signal")  # fmt: skip
    surrogate.method_name = name
    return surrogate


def load_surrogate(directory: str | Path, threads: int = 1) -> Surrogate:
    """Read a surrogate written by :meth:`Surrogate.save`; it predicts as before saving.

    A damaged file is a :class:`~metacirc.surrogates.files.SurrogateFileError` naming it."""
    directory = Path(directory)
    spec_path = directory / SPEC_FILE
    if not spec_path.is_file():
        raise FileNotFoundError(f"{directory}: no saved surrogate ({SPEC_FILE} missing)")
    with reading(spec_path):
        spec = json.loads(spec_path.read_text())
        method = str(spec["method"])
        inputs = [InputBound(name, low, high) for name, low, high in spec["inputs"]]
        outputs, settings, seed = spec["outputs"], spec["settings"], spec["seed"]
        n_train, info = int(spec["n_train"]), dict(spec.get("info", {}))
        fit_seconds = float(spec.get("fit_seconds", "nan"))  # a spec saved before timing.json
    cls = surrogate_class(method)
    registered = METHODS.get(method)
    signal = bool(spec.get("signal", registered is not None and registered.targets == "signal"))
    surrogate = cls(inputs, outputs, settings, seed, threads, signal=signal)
    surrogate.method_name = method
    surrogate._load_state(directory)
    surrogate.n_train = n_train
    surrogate.info = info
    surrogate.fit_seconds = fit_seconds
    timing = directory / TIMING_FILE
    if timing.is_file():
        with reading(timing):
            surrogate.fit_seconds = float(json.loads(timing.read_text())["fit_seconds"])
    surrogate.fitted = True
    return surrogate


# ---------------------------------------------------------------------- the methods
def _int(description: str, low: float | None = 1, **kwargs: Any) -> Setting:
    return Setting("int", description, low=low, **kwargs)


#: Training settings every network method shares (mini-batch Adam, early stopping).
NETWORK_TRAINING = {
    "learning_rate": 3e-3,
    "schedule": "cosine",
    "batch_size": 256,
    "epochs": 600,
    "patience": 60,
    "validation_fraction": 0.1,
}
NETWORK_TRAINING_SETTINGS = {
    "learning_rate": Setting("number", "Adam's initial learning rate (standardised outputs)",
                             low=0.0, high=1.0, low_open=True),
    "schedule": Setting("choice", "learning rate: constant, or cosine decay over the planned "
                        "steps to 1 % of the initial rate", choices=("constant", "cosine")),
    "batch_size": _int("training samples per optimiser step (at most the fitting part)"),
    "epochs": _int("largest number of passes over the fitting part"),
    "patience": _int("epochs without a lower validation loss before training stops"),
    "validation_fraction": Setting("number", "share of the training samples held out for "
                                   "early stopping (at least one, seeded)", low=0.0, high=1.0,
                                   low_open=True, high_open=True),
    "max_steps": _int("cap on the optimiser steps: large training sets run fewer epochs"),
}
DENSE_SETTINGS = {
    **NETWORK_TRAINING_SETTINGS,
    "hidden_layers": Setting("int_list", "widths of the hidden layers", low=1),
    "activation": Setting("choice", "activation of the hidden layers",
                          choices=("relu", "silu", "tanh", "gelu")),
    "log_outputs": Setting("bool", "learn the outputs positive on the training set as "
                           "logarithms (relative errors)"),
}

# The methods of metacirc. Defaults here are the study's defaults; config overrides them.
register(
    Method(
        "nn",
        "metacirc.surrogates.nn",
        "NeuralNetworkSurrogate",
        defaults={
            **NETWORK_TRAINING,
            "hidden_layers": [128, 128, 64],
            "activation": "silu",
            "log_outputs": True,
            "max_steps": 40000,
        },
        label="NN (128-128-64, SiLU)",
        differentiable=True,
        settings=DENSE_SETTINGS,
    )
)
register(
    Method(
        "nn_paper",
        "metacirc.surrogates.nn",
        "NeuralNetworkSurrogate",
        defaults={
            **NETWORK_TRAINING,
            "hidden_layers": [64, 32, 32],
            "activation": "relu",
            "learning_rate": 1e-3,
            "schedule": "constant",
            "log_outputs": False,
            "max_steps": 40000,
        },
        label="NN paper (64-32-32, ReLU)",
        differentiable=True,
        settings=DENSE_SETTINGS,
    )
)
register(
    Method(
        "pce",
        "metacirc.surrogates.pce",
        "PolynomialChaosSurrogate",
        defaults={
            "max_degree": 12,
            "q_values": [0.75, 1.0],
            "truncation_threshold": 1e-4,
            "lars_max_ratio": 4.0,
            "lars_max_train": 500,
            "max_basis_size": 3500,
        },
        label="PCE (OpenTURNS)",
        analytic_sobol=True,
        settings={
            "max_degree": _int("highest total degree of the candidate bases"),
            "q_values": Setting("number_list", "q-norms of the hyperbolic truncation tried",
                                low=0.0, high=1.0, low_open=True),
            "truncation_threshold": Setting("number", "terms below this share of the largest "
                                            "non-constant coefficient are dropped",
                                            low=0.0, high=1.0, high_open=True),
            "lars_max_ratio": Setting("number", "training samples per basis term below which "
                                      "LARS selects the terms", low=1.0, low_open=True),
            "lars_max_train": _int("largest training size at which LARS is tried", low=0),
            "max_basis_size": _int("largest candidate basis (terms)"),
        },
    )
)
register(
    Method(
        "gp",
        "metacirc.surrogates.gp",
        "GaussianProcessSurrogate",
        defaults={"max_train": 1000, "restarts": 0, "noise_level": 1e-5},
        label="GP (scikit-learn)",
        predicts_std=True,
        settings={
            "max_train": _int("largest training size fitted (exact GP, O(n^3)); the sweep "
                              "skips larger sizes; null: no cap", low=2, nullable=True),
            "restarts": _int("optimiser restarts of the kernel hyperparameters", low=0),
            "noise_level": Setting("number", "initial nugget variance (standardised outputs)",
                                   low=1e-10, high=1e-1),
        },
    )
)
register(
    Method(
        "lstm",
        "metacirc.surrogates.lstm",
        "LstmSurrogate",
        defaults={
            "units": 32,
            "steps": 25,
            "dense_head": 32,
            "learning_rate": 1e-2,
            "schedule": "cosine",
            "batch_size": 512,
            "epochs": 200,
            "patience": 30,
            "validation_fraction": 0.1,
            "max_steps": 1500,
        },
        targets="signal",
        label="LSTM (few-to-sequence)",
        differentiable=True,
        settings={
            **NETWORK_TRAINING_SETTINGS,
            "units": _int("width of the input embedding and of the LSTM layer"),
            "steps": _int("LSTM time steps; must divide the signal's samples"),
            "dense_head": _int("width of the dense layer after the LSTM, per step"),
        },
    )
)
register(
    Method(
        "nn_signal",
        "metacirc.surrogates.nn",
        "NeuralNetworkSurrogate",
        defaults={
            **NETWORK_TRAINING,
            "hidden_layers": [128, 128, 128],
            "activation": "silu",
            "log_outputs": False,
            "max_steps": 30000,
        },
        targets="signal",
        label="NN, whole signal (dense)",
        differentiable=True,
        settings=DENSE_SETTINGS,
    )
)
register(
    Method(
        "nn_ensemble",
        "metacirc.surrogates.ensemble",
        "EnsembleSurrogate",
        defaults={
            **METHODS["nn"].defaults,  # the members are the default network
            "members": 5,
            "calibration_fraction": 0.1,
            "sizes": "largest",
        },
        label="NN ensemble (128-128-64 members)",
        predicts_std=True,
        settings={
            **DENSE_SETTINGS,
            "members": _int("networks of the ensemble, each from its own seed", low=2),
            "calibration_fraction": Setting(
                "number", "share of the training samples held out to calibrate the spread "
                "(split-conformal; seeded)", low=0.0, high=0.5, low_open=True),
            "sizes": Setting("choice", "training sizes the sweep fits: the largest only, or "
                             "all of split.training_sizes", choices=("largest", "all")),
        },
    )
)
