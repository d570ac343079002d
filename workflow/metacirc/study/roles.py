"""Which swept method serves which application of a study entry: one copy, read by the
rules (``workflow/rules/*_common.smk``) and by the checks (:mod:`metacirc.study.checks`).

Each choice is the surrogate registry's role (:data:`metacirc.surrogates.registry.ROLES`)
applied to the entry's swept methods (:func:`metacirc.study.entries.surrogate_methods`);
no method is named here. Light on purpose: reads the parameter-space files only (no
TensorFlow, no numba).
"""

from __future__ import annotations

from typing import Any

from metacirc.parameters import ParameterSpace, ParameterSpaceError, load_parameter_space
from metacirc.study.entries import enabled_models, space_file_of, surrogate_methods
from metacirc.surrogates.registry import methods_serving, role_method


def entry_space(config: dict[str, Any], key: str) -> ParameterSpace | None:
    """The parameter-space file of study entry ``key``; None when it does not load (that
    is :func:`metacirc.study.checks.check_models`' error to report)."""
    try:
        return load_parameter_space(space_file_of(config, key))
    except (ParameterSpaceError, OSError):
        return None


def uq_method(config: dict[str, Any], key: str) -> str | None:
    """The metamodel the patient UQ loads for study entry ``key`` (the registry's role
    ``uq``: ``nn`` where swept, else the entry's first differentiable scalar method);
    None if it sweeps none."""
    return role_method("uq", surrogate_methods(config, key))


def posterior_emulator(config: dict[str, Any]) -> tuple[str, str | None]:
    """The study entry and metamodel of the posterior's likelihood: the pre-intervention
    entry's method with its own predictive variance (the registry's role
    ``emulator_variance``) where swept and ``posterior.emulator_variance``, else its UQ
    metamodel (:func:`uq_method`)."""
    key = config["uq"]["pre_model"]
    if config["posterior"]["emulator_variance"]:
        method = role_method("emulator_variance", surrogate_methods(config, key))
        if method is not None:
            return key, method
    return key, uq_method(config, key)


def inverse_role(space: ParameterSpace) -> str:
    """The registry's role of the inverse check on a model: ``inverse_signal`` for a model
    with a signal output (size > 1), else ``inverse_scalars``."""
    return "inverse_signal" if any(o.size > 1 for o in space.outputs) else "inverse_scalars"


def inverse_method(config: dict[str, Any], key: str) -> str | None:
    """The metamodel of the synthetic inverse check of entry ``key``: the first swept
    differentiable method that predicts the model's signal (an output of size > 1) or,
    for a model without one, its scalars; None when the entry sweeps none."""
    space = entry_space(config, key)
    if space is None:
        return None
    return role_method(inverse_role(space), surrogate_methods(config, key))


def inverse_entries(config: dict[str, Any]) -> list[str]:
    """The study entries whose synthetic inverse check runs: those of ``inverse.models``
    that are enabled study entries with a metamodel it can use."""
    if not config["inverse"]["enabled"]:
        return []
    entries = enabled_models(config)
    return [k for k in config["inverse"]["models"]
            if k in entries and inverse_method(config, k) is not None]


def estimated_inputs(entry: dict[str, Any], space: ParameterSpace) -> list[str]:
    """The inputs the inverse check of an entry estimates, in the order of the space:
    ``estimate`` of its ``inverse.entries`` settings, default every sampled input not in
    ``fixed``."""
    if entry.get("estimate") is not None:
        chosen = set(entry["estimate"])
    else:
        chosen = {p.name for p in space.sampled_inputs} - set(entry.get("fixed", {}))
    return [p.name for p in space.sampled_inputs if p.name in chosen]


def signal_method(swept: list[str]) -> str | None:
    """The signal metamodel of an entry sweeping ``swept``: its first method that predicts
    the signal and is differentiable (lstm before nn_signal in the default order), else
    any method that predicts the signal (the registry's role ``signal``)."""
    return role_method("signal", swept)


def sensitivity_methods(swept: list[str]) -> list[str]:
    """The metamodels of the Sobol' study of an entry sweeping ``swept``: the first
    differentiable scalar metamodel without analytic indices (a network, cheap on a large
    Saltelli design), every scalar one with analytic indices (PCE), and the signal
    metamodel."""
    sampled = methods_serving(swept, targets="scalars", differentiable=True, analytic_sobol=False)
    methods = sampled[:1] + methods_serving(swept, targets="scalars", analytic_sobol=True)
    signal = signal_method(swept)
    return methods + ([signal] if signal else [])


def spread_methods(swept: list[str]) -> list[str]:
    """The scalar metamodels of ``swept`` with a predictive std (the registry's
    ``predicts_std``): those whose emulator uncertainty the study shows."""
    return methods_serving(swept, targets="scalars", predicts_std=True)


def ensemble_method(swept: list[str]) -> str | None:
    """The method of ``swept`` whose members give the spread of the Sobol' indices (the
    registry's role ``ensemble_sobol``), or None."""
    return role_method("ensemble_sobol", swept)
