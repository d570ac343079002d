# History matching of the Windkessel model to one patient, on top of the example study
# (examples/windkessel_c/README.md, "History matching"): a few hundred runs of the C program
# where these measurements can be, instead of the 16,384 of the Sobol' design. From the
# repository root:
#   snakemake --directory examples/windkessel_c \
#     --configfile examples/windkessel_c/config/history_matching.yaml \
#     --cores 2 results/windkessel/history_matching/predictive_summary.csv
# (--configfile is relative to where snakemake starts, the results to --directory).
# The measurements are the program's outputs at heart rate 80 bpm, E_max 2.0, E_min 0.05,
# Z_c 0.06, C_a 1.2, R_p 1.2, V_s 600 mL (a hypertensive patient); the errors are the
# half-widths of uniform errors, relative to the value.
history_matching:
  entry: windkessel
  measurements:
    systolic_pressure: {value: 166.5, relative_error: 0.03}
    diastolic_pressure: {value: 104.9, relative_error: 0.03}
    stroke_volume: {value: 74.7, relative_error: 0.08}
    cardiac_output: {value: 5.98, relative_error: 0.08}
