#!/usr/bin/env bash
# Build (once) and install llama-cpp-python for this CPU family without the native flags.
#
# Why: llama-cpp-python ships only as source. Built with GGML_NATIVE=ON it picks up AMX on this
# machine's Xeon and crashes at the first decode (ggml_backend_amx_mul_mat). We build with
# GGML_NATIVE=OFF and name the instruction sets explicitly. pip's own wheel cache does not key
# on CMAKE_ARGS, so the built wheel is kept in a cache folder named after the flags: a second
# venv with the same flags installs in seconds, a change of flags rebuilds.
set -euo pipefail

py=${1:?usage: install_llama.sh PYTHON}
version=${LLAMA_CPP_VERSION:-0.3.36}
# AVX2 by default: portable across x86-64 machines from 2013 on, and as fast here as AVX-512
# without AMX (docs/benchmarks.md). AMX stays off: it crashes at the first decode on this Xeon.
# LOCALBT_LLAMA_ISA=avx512 builds AVX-512 (still without AMX) for comparison.
isa=${LOCALBT_LLAMA_ISA:-avx2}
common="-DGGML_NATIVE=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF -DGGML_AMX_BF16=OFF -DGGML_BLAS=OFF -DGGML_OPENMP=ON -DLLAMA_CURL=OFF -DLLAMA_BUILD_TESTS=OFF -DLLAMA_BUILD_EXAMPLES=OFF -DLLAMA_BUILD_SERVER=OFF"
case "$isa" in
  avx2)   flags="-DGGML_AVX=ON -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON -DGGML_AVX512=OFF" ;;
  avx512) flags="-DGGML_AVX=ON -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON -DGGML_AVX512=ON -DGGML_AVX512_VBMI=ON -DGGML_AVX512_VNNI=ON -DGGML_AVX512_BF16=ON" ;;
  *) echo "install_llama.sh: unknown LOCALBT_LLAMA_ISA=$isa (use avx2 or avx512)" >&2; exit 2 ;;
esac
cmake_args="$common $flags"

if "$py" -c "import llama_cpp, sys; sys.exit(0 if llama_cpp.__version__ == '$version' else 1)" 2>/dev/null \
   && [ -f "$("$py" -c 'import sys; print(sys.prefix)')/.llama-flags" ] \
   && [ "$(cat "$("$py" -c 'import sys; print(sys.prefix)')/.llama-flags")" = "$cmake_args" ]; then
  exit 0
fi

key=$(printf '%s %s' "$version" "$cmake_args" | sha256sum | cut -c1-16)
cache=${LOCALBT_WHEEL_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/localbt/wheels}/llama-$key
wheel=$(ls "$cache"/llama_cpp_python-"$version"-*.whl 2>/dev/null | head -n 1 || true)
if [ -z "$wheel" ]; then
  echo "Building llama-cpp-python $version ($isa; about 5 minutes on 2 cores)..."
  tmp=$(mktemp -d)
  CMAKE_ARGS="$cmake_args" CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2} \
    "$py" -m pip wheel --no-deps --no-cache-dir -q -w "$tmp" "llama-cpp-python==$version"
  mkdir -p "$cache"
  mv "$tmp"/llama_cpp_python-*.whl "$cache"/
  rm -rf "$tmp"
  wheel=$(ls "$cache"/llama_cpp_python-"$version"-*.whl | head -n 1)
fi
"$py" -m pip install -q --force-reinstall --no-deps "$wheel"
# llama-cpp-python's own runtime dependencies (diskcache, jinja2, numpy, typing-extensions).
"$py" -m pip install -q "diskcache>=5.6.1" "jinja2>=2.11.3" "typing-extensions>=4.5.0"
printf '%s' "$cmake_args" > "$("$py" -c 'import sys; print(sys.prefix)')/.llama-flags"
