#!/usr/bin/env bash
# Mutation testing of the formula modules (signal, identify, effects, models).
#
#   scripts/mutation.sh            curated: 24 formulas broken one at a time (scripts/mutants.py),
#                                  the relevant fast tests run on each; lists the survivors
#   scripts/mutation.sh --mutmut   exhaustive: mutmut over the modules of [tool.mutmut] in
#                                  pyproject.toml (thousands of mutants: hours to days on 2 cores)
#
# Needs: pip install '.[test,mutation]'. Extra arguments go to the tool (e.g. --only ea_std,
# --rev HEAD, --slow for scripts/mutants.py; --max-children 2 for mutmut run).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
if [[ "${1:-}" == "--mutmut" ]]; then
    shift
    "$PY" -m mutmut run "$@" || true
    exec "$PY" -m mutmut results
fi
exec "$PY" scripts/mutants.py "$@"
