"""Rule build_environment: a user model's own virtual environment, once per entry."""

from pathlib import Path

from metacirc.models.user.build import build_environment
from metacirc.models.user.spec import parse_simulator
from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])
entry = snakemake.params.block["entry"]
spec = parse_simulator(
    snakemake.params.block["simulator"], f"config field models.{entry}.simulator"
)
marker = Path(snakemake.output[0])
build_environment(spec, marker.parent, marker, log)
