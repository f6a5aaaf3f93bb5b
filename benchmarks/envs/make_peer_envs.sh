#!/usr/bin/env bash
# Create the peer environments used by benchmarks/run_hmm.py.
#
#   bash benchmarks/envs/make_peer_envs.sh [pomegranate|dynamax|all]
#
# Environments go under benchmarks/.envs/ (not tracked). hmmlearn is benchmarked from the
# project's own virtual environment. Each peer gets its own environment so that its
# dependencies (torch, jax) never enter the project's.
#
# torch is pinned to an exact CPU release: an unpinned or ranged `torch` resolves to a
# multi-GB CUDA build. PY311 names a Python 3.11 interpreter (the torch CPU wheel is cp311).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ENVS="$(dirname "$HERE")/.envs"
PY311="${PY311:-python3.11}"
PY_JAX="${PY_JAX:-python3.11}"
TORCH_PIN="torch==2.13.0"
WHAT="${1:-all}"

mkdir -p "$ENVS"

make_pomegranate() {
    local env="$ENVS/pomegranate"
    "$PY311" -m venv "$env"
    "$env/bin/python" -m pip install --quiet --upgrade pip
    # Torch first, exactly pinned; then pomegranate with the pin as a constraint so that pip
    # fails loudly instead of pulling another torch.
    "$env/bin/python" -m pip install --quiet "$TORCH_PIN"
    echo "$TORCH_PIN" > "$env/torch-constraint.txt"
    "$env/bin/python" -m pip install --quiet -c "$env/torch-constraint.txt" "pomegranate>=1,<2"
    "$env/bin/python" -c "import torch, pomegranate; print('pomegranate', pomegranate.__version__, 'torch', torch.__version__)"
}

make_dynamax() {
    local env="$ENVS/dynamax"
    "$PY_JAX" -m venv "$env"
    "$env/bin/python" -m pip install --quiet --upgrade pip
    "$env/bin/python" -m pip install --quiet jax jaxlib dynamax
    "$env/bin/python" -c "import jax, dynamax; print('dynamax', dynamax.__version__, 'jax', jax.__version__, jax.devices())"
}

case "$WHAT" in
    pomegranate) make_pomegranate ;;
    dynamax) make_dynamax ;;
    all) make_pomegranate; make_dynamax ;;
    *) echo "usage: $0 [pomegranate|dynamax|all]" >&2; exit 2 ;;
esac
