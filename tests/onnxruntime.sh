#!/usr/bin/env bash
# The learned policy on ONNX Runtime: installs PyPI's onnxruntime wheel (it ships
# libonnxruntime.so) into a venv, then runs the parity tests that are ignored without it.
#
# Environment (optional): ORT_VENV, venv directory (default: tests/.venv-onnxruntime);
# ORT_DYLIB_PATH, an ONNX Runtime library to use instead of the wheel's.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
venv="${ORT_VENV:-$here/.venv-onnxruntime}"

if [[ -z "${ORT_DYLIB_PATH:-}" ]]; then
    if [[ ! -x "$venv/bin/python" ]]; then
        python3 -m venv "$venv"
    fi
    # api-24 needs ONNX Runtime >= 1.24.
    "$venv/bin/python" -c 'import onnxruntime' 2>/dev/null || "$venv/bin/pip" install --quiet 'onnxruntime>=1.24'
    capi="$("$venv/bin/python" -c 'import onnxruntime, os; print(os.path.join(os.path.dirname(onnxruntime.__file__), "capi"))')"
    ORT_DYLIB_PATH="$(ls "$capi"/libonnxruntime.so.* | head -n 1)"
fi
export ORT_DYLIB_PATH
echo "== ONNX Runtime: $ORT_DYLIB_PATH"
cd "$repo"
cargo test --release --test onnx_parity_onnxruntime -- --ignored
