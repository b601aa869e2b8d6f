#!/usr/bin/env node
// Converts nsfwjs' bundled MobileNetV2 (dist/models/mobilenet_v2: the TF.js layers model as two
// UMD JavaScript modules, the manifest inline and the weight shard as one base64 string) into the
// plain TF.js layers layout that tf.loadLayersModel and dinemo::backbone read:
//   model.json        {format, generatedBy, convertedBy, modelTopology, weightsManifest}
//   group1-shard1of1.bin  the shard's bytes, unchanged (uint8-quantised tensors, per the manifest)
// It checks that the decoded shard is exactly as long as the manifest's tensors need, so a
// changed package fails here instead of in the reader.
//
//   node nsfwjs_to_tfjs_layers.js <nsfwjs package dir> <output dir>
'use strict';
const fs = require('fs');
const path = require('path');

function die(msg) {
  process.stderr.write(`nsfwjs_to_tfjs_layers.js: ${msg}\n`);
  process.exit(2);
}

const [pkg, out] = process.argv.slice(2);
if (!pkg || !out) die('usage: nsfwjs_to_tfjs_layers.js <nsfwjs package dir> <output dir>');
const src = path.join(pkg, 'dist', 'models', 'mobilenet_v2');
const model = require(path.resolve(src, 'model.min.js'));
if (!model || !model.modelTopology || !Array.isArray(model.weightsManifest)) {
  die(`${src}/model.min.js: no modelTopology/weightsManifest`);
}
if (model.weightsManifest.length !== 1) die(`expected one weight group, got ${model.weightsManifest.length}`);
const group = model.weightsManifest[0];
const shards = group.paths.map((p) => {
  const m = require(path.resolve(src, `${p}.min.js`));
  if (typeof m !== 'string') die(`${src}/${p}.min.js: expected a base64 string`);
  return Buffer.from(m, 'base64');
});
const bytesPer = {float32: 4, int32: 4, uint8: 1, uint16: 2, float16: 2};
let need = 0;
for (const w of group.weights) {
  const count = w.shape.reduce((a, b) => a * b, 1);
  const dtype = w.quantization ? w.quantization.dtype : w.dtype;
  if (!(dtype in bytesPer)) die(`${w.name}: dtype ${dtype}`);
  need += count * bytesPer[dtype];
}
const have = shards.reduce((a, b) => a + b.length, 0);
if (have !== need) die(`shards hold ${have} bytes, the manifest needs ${need}`);

fs.mkdirSync(out, {recursive: true});
const paths = group.paths.map((p) => `${p}.bin`);
shards.forEach((b, i) => fs.writeFileSync(path.join(out, paths[i]), b));
const json = {
  format: 'layers-model',
  generatedBy: `keras v${model.modelTopology.keras_version || 'unknown'}`,
  convertedBy: 'dinemo scripts/nsfwjs_to_tfjs_layers.js from nsfwjs dist/models/mobilenet_v2',
  modelTopology: model.modelTopology,
  weightsManifest: [{paths, weights: group.weights}],
};
fs.writeFileSync(path.join(out, 'model.json'), JSON.stringify(json));
process.stdout.write(`wrote ${out}/model.json and ${paths.join(', ')} (${have} bytes, ${group.weights.length} tensors)\n`);
