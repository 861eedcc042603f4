#!/usr/bin/env bash
# Set up mjxher in ./.venv with the exact package set the tests passed with (constraints.txt).
#
#   bash install.sh            # then: .venv/bin/python train.py
#
# The set is Python 3.12's: jax 0.11.2, the version the GPU runs too, has no wheels for
# Python 3.11. The interpreter is $PYTHON if set, else the first Python 3.12 found as
# `python3.12` on PATH, through pyenv, or through uv. An existing .venv of another
# Python is replaced.
set -euo pipefail
cd "$(dirname "$0")"
want=3.12

is_wanted() {  # is_wanted PYTHON: it runs and is Python $want
  [[ -n $1 ]] && "$1" -c "import sys; sys.exit(sys.version_info[:2] != (3, 12))" 2>/dev/null
}

find_python() {
  if [[ -n ${PYTHON:-} ]]; then echo "$PYTHON"; return; fi
  local found
  found=$(command -v "python$want" 2>/dev/null || true)
  if is_wanted "$found"; then echo "$found"; return; fi
  if command -v pyenv >/dev/null; then  # installed but not on PATH (pyenv's shim says so)
    for found in "$(pyenv root)"/versions/"$want".*/bin/python"$want"; do
      if is_wanted "$found"; then echo "$found"; return; fi
    done
  fi
  if command -v uv >/dev/null; then
    found=$(uv python find "$want" 2>/dev/null || true)
    if is_wanted "$found"; then echo "$found"; return; fi
  fi
}

python=$(find_python)
if ! is_wanted "$python"; then
  echo "error: mjxher's tested set needs Python $want (found ${python:-none}): install it" \
    "(pyenv install $want, uv python install $want, or your system's python$want package)" \
    "or set PYTHON=/path/to/python$want" >&2
  exit 1
fi
if [[ -x .venv/bin/python ]] && ! is_wanted .venv/bin/python; then
  echo "install.sh: .venv is not Python $want: making it again"
  rm -rf .venv
fi
echo "install.sh: Python $("$python" -c 'import sys; print(sys.version.split()[0])') ($python) into .venv"
[[ -x .venv/bin/python ]] || "$python" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[dev]" -c constraints.txt
echo "install.sh: done; run .venv/bin/python train.py"
