#!/usr/bin/env bash
# For the test suite: where npm is installed, installs the Khronos glTF-Validator at the version
# and checksum of scripts/gltf-validator's lock file (a test checks the `.glb` with it), into
# `$MYOFACE_GLTF_VALIDATOR` or the user cache folder. Without npm the test says it is skipped.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
validator="${MYOFACE_GLTF_VALIDATOR:-${XDG_CACHE_HOME:-$HOME/.cache}/myoface/gltf-validator}"
if [ -f "$validator/node_modules/gltf-validator/package.json" ] &&
  cmp -s "$here/gltf-validator/package-lock.json" "$validator/package-lock.json"; then
  echo "myoface: glTF validator present ($validator)"
elif command -v npm >/dev/null && command -v node >/dev/null; then
  echo "myoface: installing the Khronos glTF-Validator 2.0.0-dev.3.10 from npm into $validator (a test checks the .glb with it)"
  mkdir -p "$validator"
  cp "$here/gltf-validator/package.json" "$here/gltf-validator/package-lock.json" "$validator/"
  if ! (cd "$validator" && npm ci --no-audit --no-fund --silent >/dev/null); then
    echo "myoface: npm could not install the glTF validator; the test that uses it will say it is skipped" >&2
  fi
else
  echo "myoface: no npm here, so the test that checks the .glb with the Khronos glTF-Validator will say it is skipped (apt-get install npm to run it)"
fi
