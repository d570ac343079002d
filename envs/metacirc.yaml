# Conda environment for `snakemake --use-conda` (every rule names it). The same pins as
# envs/requirements.txt; the README's commands use a virtual environment instead, since
# the packages come from PyPI.
name: metacirc
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
      - -e ..
