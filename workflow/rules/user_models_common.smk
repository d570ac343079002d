# Helpers of the user-model rules (user_models.smk) and of the simulation shards of a user
# entry (simulate.smk, simulate_waves.smk), kept apart from the rules as --lint asks. An entry's
# folders are metacirc.models.user.build.user_paths, the ones its model runs with.

from metacirc.models.user.build import user_paths


def user_simulator_block(entry):
    """The raw ``simulator:`` block of study entry ``entry`` (``{}`` for a built-in model)."""
    return (CONFIG["models"].get(entry) or {}).get("simulator") or {}


def user_marker(entry, folder):
    """The file that says the entry's ``folder`` (``"build"`` or ``"env"``) is made:
    ``results/<entry>/simulator/<folder>/.built`` (``entry`` may be ``"{entry}"``)."""
    return str(user_paths(entry)[folder] / ".built")


def user_shard_needs(wildcards):
    """Input function: what a simulation shard of the job's entry needs first, the markers
    of its build and of its environment where its block has them (nothing for a built-in
    model)."""
    block = user_simulator_block(wildcards.entry)
    needs = []
    if block.get("build"):
        needs.append(user_marker(wildcards.entry, "build"))
    if block.get("environment"):
        needs.append(user_marker(wildcards.entry, "env"))
    return needs


def user_build_needs(wildcards):
    """Input function of the entry's build: its sources, its space file, and its
    environment (a build command may run ``{python}``)."""
    block = user_simulator_block(wildcards.entry)
    needs = [*(block.get("build") or {}).get("sources", []), space_file(wildcards)]
    if block.get("environment"):
        needs.append(user_marker(wildcards.entry, "env"))
    return needs


def user_environment_needs(wildcards):
    """Input function of the entry's environment: its requirements file."""
    return [(user_simulator_block(wildcards.entry).get("environment") or {})["requirements"]]


def user_rule_params(wildcards):
    """Rule params of the build rules: the entry's key and its raw block."""
    return {"entry": wildcards.entry, "simulator": user_simulator_block(wildcards.entry)}


def user_shard_threads(wildcards):
    """Threads of a simulation shard: the entry's ``simulator.threads``, else
    ``simulation.threads``."""
    return (user_simulator_block(wildcards.entry).get("threads")
            or CONFIG["simulation"]["threads"])


def user_shard_request(key, study_request):
    """Resource function of a simulation shard: the entry's own ``simulator.<key>``
    (``mem_mb`` in MB, ``runtime_min`` in minutes) times the attempt (a retry asks for
    more), else ``study_request(wildcards, attempt)``."""

    def request(wildcards, attempt):
        own = user_simulator_block(wildcards.entry).get(key)
        return own * attempt if own is not None else study_request(wildcards, attempt)

    return request
