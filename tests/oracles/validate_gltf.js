// Khronos glTF validator oracle: node validate_gltf.js FILE(.glb|.gltf)
// Prints one JSON line {errors, warnings, infos, hints, messages} and exits 0 when the validator
// ran (the caller checks the counts). External resources are read from the file's folder only.
// gltf-validator is found through NODE_PATH (DINEMO_NODE_ORACLES_DIR/node_modules).
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const file = process.argv[2];
if (!file) {
  console.error('usage: node validate_gltf.js FILE');
  process.exit(2);
}
const bytes = new Uint8Array(fs.readFileSync(file));
const folder = path.dirname(path.resolve(file));
validator
  .validateBytes(bytes, {
    uri: path.basename(file),
    format: file.toLowerCase().endsWith('.glb') ? 'glb' : 'gltf',
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        const p = path.resolve(folder, decodeURIComponent(uri));
        if (!p.startsWith(folder + path.sep)) return reject(new Error('outside the model folder'));
        fs.readFile(p, (err, data) => (err ? reject(err) : resolve(new Uint8Array(data))));
      }),
  })
  .then((report) => {
    const i = report.issues;
    console.log(JSON.stringify({
      validator: report.validatorVersion,
      errors: i.numErrors,
      warnings: i.numWarnings,
      infos: i.numInfos,
      hints: i.numHints,
      messages: i.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ''}: ${m.message}`),
    }));
  })
  .catch((e) => {
    console.error('validator failed: ' + e);
    process.exit(3);
  });
