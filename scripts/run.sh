#!/usr/bin/env bash
# The main job on a built-in default: sets up what is missing, then solves the face for a
# smile with the jaw a little open (zygomaticus major 0.8, orbital orbicularis oculi 0.5, jaw
# rotation 0.25) on the GPU (Mesa lavapipe when there is no GPU), writes out/face.glb and draws
# it to out/face.png.
# Extra arguments go to `myoface sim` (see `myoface sim --help`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}" NODEVICE_SELECT=1
mkdir -p out
echo "myoface: building and running \`myoface sim\` (the first build takes a few minutes)"
if [ $# -eq 0 ]; then
  smile=(--muscle zygomaticus_major=0.8 --muscle orbicularis_oculi_orbital=0.5 --jaw-rotation 0.25)
  cargo run --release --quiet -p myoface-app -- sim "${smile[@]}" -o out/face.glb
  echo "myoface: drawing the same face with \`myoface render\`"
  cargo run --release --quiet -p myoface-app -- render "${smile[@]}" -o out/face.png
else
  cargo run --release --quiet -p myoface-app -- sim "$@"
fi
