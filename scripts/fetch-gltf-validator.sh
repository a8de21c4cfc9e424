#!/usr/bin/env bash
# For the test suite: where npm is installed, installs the Khronos glTF-Validator at the version
# and checksum of scripts/gltf-validator's lock file (a test checks the `.glb` with it), into
# `$MYOFACE_GLTF_VALIDATOR` or the user cache folder. Nothing here stops the tests: without npm,
# or when the install fails, the tests that use the validator say they are skipped (or fail,
# where MYOFACE_REQUIRE_GLTF_VALIDATOR=1 asks for the validator, as .ci/run does where npm is).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cache="${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}"
validator="${MYOFACE_GLTF_VALIDATOR:-$cache/myoface/gltf-validator}"
# The tests read a relative path from the repository root, as this script (run from there) does.
case "$validator" in
  /*) ;;
  *) validator="$(cd "$here/.." && pwd)/$validator" ;;
esac
lock="$here/gltf-validator/package-lock.json"
if [ -f "$validator/node_modules/gltf-validator/package.json" ] &&
  cmp -s "$lock" "$validator/package-lock.json"; then
  echo "myoface: glTF validator present ($validator)"
elif command -v npm >/dev/null && command -v node >/dev/null; then
  echo "myoface: installing the Khronos glTF-Validator 2.0.0-dev.3.10 from npm into $validator (a test checks the .glb with it)"
  if ! (mkdir -p "$validator" &&
    cp "$here/gltf-validator/package.json" "$lock" "$validator/" &&
    cd "$validator" && npm ci --prefer-offline --no-audit --no-fund --silent >/dev/null); then
    echo "myoface: the glTF validator could not be installed in $validator; the tests that use it will say so" >&2
  fi
else
  echo "myoface: no npm here, so the tests that check the .glb with the Khronos glTF-Validator will say they are skipped (apt-get install npm to run them)"
fi
