#!/usr/bin/env bash
# Run a command inside modbot's virtual environment (.venv/ at the repository root), creating or
# updating it first when pyproject.toml has changed since the last install.
#
#   tools/venv.sh modbot demo        tools/venv.sh pytest -q
#
# On a machine without an NVIDIA GPU it installs a CPU build of PyTorch first: a local 2.13.0 CPU
# wheel if pip can see one, else PyTorch's CPU index (MODBOT_TORCH_CPU_INDEX overrides it). With a
# GPU, torch comes from PyPI as usual.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${MODBOT_PYTHON:-python3}"
stamp="$venv/.modbot-installed"
want="$(cat "$root/pyproject.toml" "$root/tools/venv.sh" | sha256sum | cut -d' ' -f1)"

if [[ ! -x "$venv/bin/python" ]]; then
  echo "modbot: creating $venv" >&2
  "$python" -m venv "$venv"
fi
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
  pip=("$venv/bin/python" -m pip --disable-pip-version-check -q)
  if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
    if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
      echo "modbot: GPU found, installing PyTorch from PyPI" >&2
    elif "${pip[@]}" download --no-index --no-deps -d "$(mktemp -d)" "torch==2.13.0" >/dev/null 2>&1; then
      echo "modbot: no GPU, installing the local CPU build of PyTorch 2.13.0" >&2
      "${pip[@]}" install "torch==2.13.0"
    else
      index="${MODBOT_TORCH_CPU_INDEX:-https://download.pytorch.org/whl/cpu}"
      echo "modbot: no GPU, installing a CPU build of PyTorch from $index" >&2
      "${pip[@]}" install torch --index-url "$index" \
        || echo "modbot: CPU index unreachable; torch will come from PyPI" >&2
    fi
  fi
  echo "modbot: installing modbot and its dependencies into $venv" >&2
  "${pip[@]}" install -e "$root[test]"
  echo "$want" > "$stamp"
fi
# modbot's compiled parts (the table PARTS in modbot/compiled.py): built once per source
# version, so the first env does not pay the minute the torque law takes. Without a compiler
# modbot runs their Python twins, with the same results.
native_stamp="$venv/.modbot-native"
native_want="$("$venv/bin/python" -m modbot.build --fingerprint)"
if [[ "${MODBOT_NATIVE:-auto}" != "0" && "$(cat "$native_stamp" 2>/dev/null)" != "$native_want" ]]; then
  if "$venv/bin/python" -m modbot.build; then
    echo "$native_want" > "$native_stamp"
  fi
fi
export PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"  # one torch thread per process (faster here)
if [[ $# -eq 0 ]]; then
  exit 0
fi
exec "$@"
