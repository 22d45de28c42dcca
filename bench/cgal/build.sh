#!/usr/bin/env bash
# Build the CGAL SDF segmentation peer baseline (bench/cgal/build/sdf_segment).
#
# Idempotent: installs libcgal-dev, libeigen3-dev and g++ with apt-get only if
# dpkg reports one of them missing, and recompiles only when the binary is
# missing or older than the source (or this script). Safe to run repeatedly.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
src="$here/sdf_segment.cpp"
out_dir="$here/build"
bin="$out_dir/sdf_segment"

packages=(libcgal-dev libeigen3-dev g++)
missing=()
for pkg in "${packages[@]}"; do
    if ! dpkg -s "$pkg" >/dev/null 2>&1; then
        missing+=("$pkg")
    fi
done
if ((${#missing[@]} > 0)); then
    echo "build.sh: installing ${missing[*]}" >&2
    sudo_cmd=()
    if [[ $(id -u) -ne 0 ]]; then
        sudo_cmd=(sudo)
    fi
    "${sudo_cmd[@]}" apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq \
        --no-install-recommends "${missing[@]}" >&2
fi

if [[ -x "$bin" && "$bin" -nt "$src" && "$bin" -nt "${BASH_SOURCE[0]}" ]]; then
    exit 0
fi

mkdir -p "$out_dir"
echo "build.sh: compiling $bin" >&2
# Build into a temporary file and rename, so an interrupted build never leaves
# a truncated binary that looks newer than the source.
tmp="$(mktemp "$out_dir/sdf_segment.XXXXXX")"
trap 'rm -f "$tmp"' EXIT
g++ -std=c++17 -O2 -DNDEBUG -DCGAL_EIGEN3_ENABLED -I/usr/include/eigen3 \
    -o "$tmp" "$src" -lgmp -lmpfr
chmod 755 "$tmp"
mv -f "$tmp" "$bin"
trap - EXIT
