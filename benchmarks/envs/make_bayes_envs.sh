#!/usr/bin/env bash
# Create the environment used by `python -m benchmarks.bayes` (the pymc-extras row).
#
#   bash benchmarks/envs/make_bayes_envs.sh
#
# pymc-extras 0.15.1 requires pymc<6.4 and pytensor<3.4, so it cannot share the project's
# environment (pymc 6.4). It gets its own under benchmarks/.envs/pymc-extras (not tracked);
# bayes_intent is put on its path (no install) so the same data and EM code are used.
# PY312 names a Python 3.12 interpreter (default: pyenv's 3.12.1 when pyenv is present).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$(dirname "$HERE")")"
ENVS="$(dirname "$HERE")/.envs"
if [[ -z "${PY312:-}" ]]; then
    if command -v pyenv >/dev/null 2>&1 && [[ -x "$(pyenv root)/versions/3.12.1/bin/python3" ]]; then
        PY312="$(pyenv root)/versions/3.12.1/bin/python3"
    else
        PY312="python3.12"
    fi
fi

mkdir -p "$ENVS"
env="$ENVS/pymc-extras"
"$PY312" -m venv "$env"
"$env/bin/python" -m pip install --quiet --upgrade pip
# pulls pymc 6.3 / pytensor 3.3; nutpie is left out: the comparison is PyMC's own NUTS
"$env/bin/python" -m pip install --quiet "pymc-extras==0.15.1" numba
# the project's own code is used from the source tree
"$env/bin/python" -c "import site, sys; open(site.getsitepackages()[0] + '/bayes_intent_src.pth', 'w').write(sys.argv[1] + '\n')" "$ROOT"
"$env/bin/python" -c "import pymc, pytensor, pymc_extras; print('pymc', pymc.__version__, 'pytensor', pytensor.__version__, 'pymc-extras', pymc_extras.__version__)"
