#!/usr/bin/env bash
# Baselines of the co-actuation benchmark: scipy's SLSQP (the analogue of the fmincon
# paper 3 used) and quadprog (a dense Goldfarb–Idnani QP solver) for CF1–CF3, and scipy's
# linprog with HiGHS's dual simplex for CF4's LP, called from Python on every frame of
# one gait cycle, on the same problems myostim solves. Installs what it needs
# into benches/python/.venv (numpy, scipy, quadprog, maturin, and myostim's wheel, which
# gives each frame's problem data), then runs coactuation_baseline.py.
#
# Run from the repository root: bash benches/python/coactuation_baseline.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q numpy 'scipy>=1.11' 'quadprog>=0.1.11' 'maturin>=1.8,<2'
(cd "$root/python" && "$venv/bin/maturin" build --release -q -o "$here/.wheels")
"$venv/bin/pip" install -q --force-reinstall --no-deps "$here"/.wheels/myostim-*.whl
"$venv/bin/python" "$here/coactuation_baseline.py" "$@"
