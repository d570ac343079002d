"""Rule build_simulator: compile a user model's program once (its simulator.build)."""

from pathlib import Path

from metacirc.models.user.build import build_simulator, environment_python, user_paths
from metacirc.models.user.spec import parse_simulator
from metacirc.rule_logging import log_to

log = log_to(snakemake.log[0])
entry = snakemake.params.block["entry"]
spec = parse_simulator(
    snakemake.params.block["simulator"], f"config field models.{entry}.simulator"
)
marker = Path(snakemake.output[0])
env_python = (str(environment_python(user_paths(entry)["env"]).absolute())
              if spec.environment is not None else None)
build_simulator(spec, marker.parent.absolute(), marker, log, env_python)
