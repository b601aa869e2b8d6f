#!/usr/bin/env node
// TensorFlow.js oracle (pure-JS @tensorflow/tfjs, CPU backend): runs a TF.js layers model on one
// (H, W, C) float32 .npy input and writes the activation of each requested layer as an (h, w, c)
// float32 .npy named <layer>.npy. Used by tests/backbone only as the reference runtime.
//
//   node tfjs_run.js --model model.json --input x.npy --layers a,b,c --out-dir dir
//
// The topology is cut to the layers the requested ones depend on and its input shape set to the
// input's, so that a 224x224 model runs at any size (its classifier head would not build).
'use strict';
const fs = require('fs');
const path = require('path');

function die(msg) {
  process.stderr.write(`tfjs_run.js: ${msg}\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const a = {};
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || argv[i + 1] === undefined) die(`bad argument ${argv[i]}`);
    a[argv[i].slice(2).replace(/-([a-z])/g, (_, c) => c.toUpperCase())] = argv[i + 1];
  }
  for (const k of ['model', 'input', 'layers', 'outDir']) if (!a[k]) die(`--${k} is required`);
  a.layers = a.layers.split(',');
  return a;
}

function readNpy(file) {
  const buf = fs.readFileSync(file);
  if (buf.toString('latin1', 0, 6) !== '\x93NUMPY') die(`${file}: not a .npy file`);
  const major = buf[6];
  const hlen = major === 1 ? buf.readUInt16LE(8) : buf.readUInt32LE(8);
  const hstart = major === 1 ? 10 : 12;
  const header = buf.toString('latin1', hstart, hstart + hlen);
  if (!/'descr':\s*'<f4'/.test(header) || /'fortran_order':\s*True/.test(header)) die(`${file}: not C-order <f4`);
  const dims = /'shape':\s*\(([^)]*)\)/.exec(header)[1].split(',').map((s) => s.trim()).filter((s) => s).map(Number);
  const off = hstart + hlen;
  const data = new Float32Array(buf.buffer.slice(buf.byteOffset + off, buf.byteOffset + buf.length));
  if (data.length !== dims.reduce((x, y) => x * y, 1)) die(`${file}: size does not match shape ${dims}`);
  return {dims, data};
}

function writeNpy(file, dims, data) {
  let header = `{'descr': '<f4', 'fortran_order': False, 'shape': (${dims.join(', ')}${dims.length === 1 ? ',' : ''}), }`;
  const pad = 64 - ((10 + header.length + 1) % 64);
  header += ' '.repeat(pad % 64) + '\n';
  const head = Buffer.alloc(10);
  head.write('\x93NUMPY', 0, 'latin1');
  head[6] = 1;
  head[7] = 0;
  head.writeUInt16LE(header.length, 8);
  fs.writeFileSync(file, Buffer.concat([head, Buffer.from(header, 'latin1'), Buffer.from(data.buffer, data.byteOffset, data.byteLength)]));
}

async function main() {
  const a = parseArgs(process.argv.slice(2));
  const tf = require('@tensorflow/tfjs');
  await tf.setBackend('cpu');
  const json = JSON.parse(fs.readFileSync(a.model, 'utf8'));
  const input = readNpy(a.input);
  if (input.dims.length !== 3) die(`${a.input}: expected (H, W, C), got (${input.dims})`);

  const topo = JSON.parse(JSON.stringify(json.modelTopology));
  const cfg = (topo.model_config || topo).config;
  const byName = new Map(cfg.layers.map((l) => [l.name, l]));
  const keep = new Set();
  const stack = [...a.layers];
  while (stack.length) {
    const n = stack.pop();
    if (keep.has(n)) continue;
    const l = byName.get(n);
    if (!l) die(`layer ${n} is not in the model`);
    keep.add(n);
    for (const node of l.inbound_nodes) for (const e of node) stack.push(e[0]);
  }
  cfg.layers = cfg.layers.filter((l) => keep.has(l.name));
  for (const l of cfg.layers) {
    if (l.class_name === 'InputLayer') l.config.batch_input_shape = [null, ...input.dims];
  }
  cfg.output_layers = a.layers.map((n) => [n, 0, 0]);

  const dir = path.dirname(a.model);
  const specs = [];
  const chunks = [];
  for (const g of json.weightsManifest) {
    specs.push(...g.weights);
    for (const p of g.paths) chunks.push(fs.readFileSync(path.join(dir, p)));
  }
  const all = Buffer.concat(chunks);
  const weightData = all.buffer.slice(all.byteOffset, all.byteOffset + all.length);
  const handler = {load: async () => ({modelTopology: topo, weightSpecs: specs, weightData, format: 'layers-model'})};
  const model = await tf.loadLayersModel(handler, {strict: false});
  const x = tf.tensor4d(input.data, [1, ...input.dims]);
  let ys = model.predict(x);
  if (!Array.isArray(ys)) ys = [ys];
  fs.mkdirSync(a.outDir, {recursive: true});
  for (let i = 0; i < ys.length; ++i) {
    const d = ys[i].shape.slice(1);
    writeNpy(path.join(a.outDir, `${a.layers[i]}.npy`), d, await ys[i].data());
  }
  process.stdout.write(`tfjs ${tf.version.tfjs} (${tf.getBackend()}): wrote ${ys.length} layers to ${a.outDir}\n`);
}

main().catch((e) => die(e.stack || String(e)));
