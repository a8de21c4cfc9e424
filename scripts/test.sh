#!/usr/bin/env bash
# The test suite: sets up what is missing (and, where npm is, the glTF validator), then runs every
# test of the workspace on the fallback GPU adapter (Mesa lavapipe), in the release profile (the
# simulation is too slow unoptimised; benchmarks share the same build).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
bash scripts/fetch-gltf-validator.sh
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}" NODEVICE_SELECT=1
echo "myoface: building and running the tests (a cold build takes about 5 minutes on 2 cores)"
cargo test --release --workspace "$@"
