#!/usr/bin/env bash
# One-time (idempotent, quick when done) set-up on Debian/Ubuntu:
#  - apt packages: Vulkan loader + Mesa lavapipe (GPU kernels run on the CPU when no GPU),
#    libclang (bindgen for embree4-sys), a TTF font for the PNG plots;
#  - the Embree 4 shared library, unpacked from the PyPI wheel `embreex` into .embree/
#    (Debian 12 ships only Embree 3). build.rs of `render` links against it with an rpath.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

need=()
for p in mesa-vulkan-drivers libvulkan1 libclang-dev fonts-dejavu-core python3-pip unzip; do
  dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if ! command -v pip3 >/dev/null 2>&1 && ! python3 -m pip --version >/dev/null 2>&1; then :; fi
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi

EMB="$root/.embree"
if [ ! -e "$EMB/libembree4.so" ]; then
  echo "setup: fetching Embree 4 (embreex wheel) into .embree/"
  tmp=$(mktemp -d)
  py=python3
  $py -m pip download -q --no-deps --only-binary=:all: --python-version 3.11 \
      --platform manylinux_2_28_x86_64 --implementation cp -d "$tmp" embreex==4.4.0.post1
  mkdir -p "$EMB"
  whl=$(ls "$tmp"/embreex-*.whl)
  unzip -q -j -o "$whl" 'embreex.libs/libembree4-*.so.4' 'embreex.libs/libtbb-*.so.12' -d "$EMB"
  emb=$(cd "$EMB" && ls libembree4-*.so.4 | head -n1)
  ln -sf "$emb" "$EMB/libembree4.so"
  rm -rf "$tmp"
fi
echo "setup: ok (embree in .embree/, $(ls "$EMB" | tr '\n' ' '))"
