"""What each model reads and computes: its input and output names, declared once.

A parameter-space file gives every input and output its unit, bounds and description; the
model's code gives the equations, which read certain inputs by name and produce certain
outputs. This module is where the code's side is declared, so that a file that does not
fit its model (an input removed, an output renamed, an extra input that the model would
ignore while a study sampled it as one more Saltelli dimension) is rejected when the file
is read, naming the file, the names missing or unknown and what the model expects. The
model modules take their name lists from here.

Light on purpose (no numba, no model module): the study config is checked with it at
Snakemake's parse time, which every job repeats.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from metacirc.parameters import ParameterSpace


@dataclass(frozen=True)
class ModelInterface:
    """Input and output names of one model.

    ``inputs``: every input the equations read (sampled or held at its default), in the
    order the model's code uses. ``outputs``: every declared output, in file order.
    ``signals``: the outputs that are signals (``size`` >= 2 columns); the others are
    scalars (``size`` 1).
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    signals: tuple[str, ...] = ()


#: Model 1 (liver): six targets, the heart, the vena cava and the two hemi-livers.
LIVER = ModelInterface(
    inputs=(
        "lv_active_elastance", "lv_passive_elastance", "rv_active_elastance",
        "rv_passive_elastance", "la_active_elastance", "la_passive_elastance",
        "ra_active_elastance", "ra_passive_elastance", "vena_cava_compliance",
        "target_mean_arterial_pressure", "target_portal_pressure", "target_vena_cava_pressure",
        "target_cardiac_output", "target_hepatic_artery_flow", "target_portal_vein_flow",
        "left_liver_volume", "right_liver_volume", "heart_rate",
    ),
    outputs=(
        "mean_arterial_pressure", "portal_pressure", "vena_cava_pressure", "cardiac_output",
        "hepatic_artery_flow", "portal_vein_flow", "lv_ejection_fraction", "mean_la_pressure",
        "peak_pa_pressure", "ra_end_diastolic_volume", "rv_end_diastolic_volume",
        "la_end_diastolic_volume",
    ),
)

#: Model 2 (pah): every parameter of the model, in the order of its parameter row.
PAH = ModelInterface(
    inputs=(
        # The ten metamodel inputs (sampled).
        "pulmonary_vascular_resistance", "systemic_vascular_resistance", "shunt_diameter",
        "shunt_loss_coefficient", "ventricular_max_active_stress", "rv_unloaded_volume",
        "rv_wall_volume", "ra_wall_volume", "proximal_distal_resistance_ratio",
        "rv_activation_onset",
        # Heart.
        "heart_rate", "lv_wall_volume", "la_wall_volume", "lv_unloaded_volume",
        "la_unloaded_volume", "ra_unloaded_volume", "atrial_max_active_stress",
        "lv_activation_onset", "la_activation_onset", "ra_activation_onset",
        "ventricular_passive_scale", "ventricular_passive_exponent", "atrial_passive_scale",
        "atrial_passive_exponent", "ventricular_twitch_duration_slope",
        "atrial_twitch_duration_slope", "twitch_rise_time", "twitch_decay_time",
        "sarcomere_reference_length", "series_elastic_stiffness", "isometric_length_slope",
        "contractile_reference_length", "twitch_length_offset", "unloaded_shortening_velocity",
        # Circulation.
        "ascending_aorta_compliance", "descending_aorta_compliance", "upper_body_compliance",
        "lower_body_compliance", "systemic_venous_compliance", "main_pa_compliance",
        "left_pa_compliance", "right_pa_compliance", "pulmonary_venous_compliance",
        "aortic_arch_resistance", "systemic_venous_resistance", "pulmonary_venous_resistance",
        "pa_left_flow_fraction", "upper_body_flow_fraction", "blood_volume",
        "inflow_valve_resistance", "outflow_valve_resistance",
        # Shunt.
        "shunt_length", "blood_viscosity", "blood_density",
    ),
    outputs=(
        "rv_stroke_volume", "lv_stroke_volume", "mean_aortic_pressure", "mean_pa_pressure",
        "mean_shunt_gradient", "pa_diastolic_pressure", "pa_systolic_pressure",
        "aortic_systolic_pressure", "aortic_diastolic_pressure", "qp_qs_ratio",
    ),
)

#: Model 3 (perfusion): hemodynamics and transport inputs; the organ signal and features.
PERFUSION = ModelInterface(
    inputs=(
        "stenosis_area_reduction", "cardiac_output", "mean_arterial_pressure",
        "elimination_rate", "organ_flow_fraction", "body_weight", "specific_blood_volume",
        "heart_rate", "recirculation_time",
    ),
    outputs=("concentration", "peak_time", "peak_concentration", "area_under_curve",
             "organ_flow"),
    signals=("concentration",),
)

#: Model name -> its interface (the names of ``metacirc.models.REGISTRY``; a test checks).
INTERFACES: dict[str, ModelInterface] = {"liver": LIVER, "pah": PAH, "perfusion": PERFUSION}


def _names(names: list[str] | set[str]) -> str:
    return ", ".join(sorted(names)) if names else "none"


#: Up to this many expected names are listed in an error; more are referred to the file.
LISTED_NAMES = 12


def _expected(model: str, kind: str, names: tuple[str, ...]) -> str:
    if len(names) <= LISTED_NAMES:
        return f"{len(names)} {kind}: {', '.join(names)}"
    return f"{len(names)} {kind}, those of the shipped config/models/{model}.yaml"


def interface_problems(space: ParameterSpace) -> list[str]:
    """What in ``space`` does not fit the interface of its model (empty when it fits, or
    when ``space.name`` is no model of :data:`INTERFACES`), one line per problem."""
    interface = INTERFACES.get(space.name)
    if interface is None:
        return []
    problems = []
    given = [p.name for p in space.inputs]
    missing = [n for n in interface.inputs if n not in given]
    unknown = [n for n in given if n not in interface.inputs]
    if missing or unknown:
        problems.append(
            f"inputs do not fit the {space.name} model: missing {_names(missing)}; "
            f"unknown {_names(unknown)}; the model reads exactly "
            f"{_expected(space.name, 'inputs', interface.inputs)}"
        )
    declared = [o.name for o in space.outputs]
    missing = [n for n in interface.outputs if n not in declared]
    unknown = [n for n in declared if n not in interface.outputs]
    if missing or unknown:
        problems.append(
            f"outputs do not fit the {space.name} model: missing {_names(missing)}; "
            f"unknown {_names(unknown)}; the model computes exactly "
            f"{_expected(space.name, 'outputs', interface.outputs)}"
        )
    for output in space.outputs:
        if output.name not in interface.outputs:
            continue
        is_signal = output.name in interface.signals
        if is_signal and output.size < 2:
            problems.append(
                f"output {output.name} is a signal of the {space.name} model: its size (the "
                f"number of time samples) must be at least 2, got {output.size}"
            )
        elif not is_signal and output.size != 1:
            problems.append(
                f"output {output.name} of the {space.name} model is a scalar: size must be "
                f"1 (or left out), got {output.size}"
            )
    return problems
