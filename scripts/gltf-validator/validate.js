// Checks a glTF file with the Khronos glTF-Validator and prints its report as JSON on stdout:
//   NODE_PATH=DIR/node_modules node scripts/gltf-validator/validate.js FILE.glb
// where DIR is the folder scripts/fetch-gltf-validator.sh installs the validator into. Exits 1 when the
// validator itself could not run or read the file.
const fs = require('fs');
const validator = require('gltf-validator');

const path = process.argv[2];
if (!path) {
  console.error('usage: node validate.js FILE.glb');
  process.exit(1);
}
validator
  .validateBytes(new Uint8Array(fs.readFileSync(path)), { maxIssues: 200 })
  .then((report) => console.log(JSON.stringify(report)))
  .catch((error) => {
    console.error(`the glTF validator could not read ${path}: ${error}`);
    process.exit(1);
  });
