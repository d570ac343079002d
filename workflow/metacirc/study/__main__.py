"""``python -m metacirc.study FILE...``: check study config files (their YAML syntax, with
line and column, then the schema); print each file's problems; exit status 1 if any."""

from __future__ import annotations

import sys

import yaml

from metacirc.study.schema import ConfigError, check_yaml_syntax, validate_config


def main(paths: list[str]) -> int:
    """``python -m metacirc.study FILE...``: check study config files (their YAML syntax,
    with line and column, then the schema); print each file's problems; exit status 1 if
    any."""
    failed = 0
    for path in paths:
        try:
            check_yaml_syntax(path)
            with open(path, encoding="utf-8") as handle:
                validate_config(yaml.safe_load(handle))
        except (ConfigError, OSError) as error:
            failed += 1
            print(f"{path}: {error}" if isinstance(error, OSError) else error, file=sys.stderr)
        else:
            print(f"{path}: valid study config")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
