#!/usr/bin/env node
// onnxruntime-node oracle: runs one ONNX model on a float32 .npy input and writes the first output
// (or --output-name) as a float32 .npy. Used by the tests only as an independent reference runtime.
//
//   node ort_run.js --model m.onnx --input x.npy --output y.npy [--threads 2] [--output-name features]
//   node ort_run.js --model m.onnx --input x.npy --bench 20 [--warmup 3] [--threads 1]
//       -> prints {"load_ms": ..., "run_ms": [...], "cpu_ms": [...]} (per-run wall time around
//          session.run, and the process CPU time of all threads in the same interval)
//
// Module lookup: NODE_PATH (the npm folder of tests/oracles/package.json) or a node_modules next to it.
'use strict';
const fs = require('fs');
const path = require('path');

function die(msg) {
  process.stderr.write(`ort_run.js: ${msg}\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const a = {threads: 1, warmup: 3};
  for (let i = 0; i < argv.length; i += 2) {
    const k = argv[i], v = argv[i + 1];
    if (!k.startsWith('--') || v === undefined) die(`bad argument ${k}`);
    a[k.slice(2).replace(/-([a-z])/g, (_, c) => c.toUpperCase())] = v;
  }
  if (!a.model || !a.input) die('--model and --input are required');
  if (!a.output && !a.bench) die('give --output or --bench');
  a.threads = parseInt(a.threads, 10);
  a.warmup = parseInt(a.warmup, 10);
  if (a.bench) a.bench = parseInt(a.bench, 10);
  return a;
}

// Minimal .npy (v1/v2/v3) reader for little-endian float32 C-order arrays.
function readNpy(file) {
  const buf = fs.readFileSync(file);
  if (buf.length < 10 || buf.toString('latin1', 0, 6) !== '\x93NUMPY') die(`${file}: not a .npy file`);
  const major = buf[6];
  const hlen = major === 1 ? buf.readUInt16LE(8) : buf.readUInt32LE(8);
  const hstart = major === 1 ? 10 : 12;
  const header = buf.toString('latin1', hstart, hstart + hlen);
  const descr = /'descr':\s*'([^']+)'/.exec(header);
  const fortran = /'fortran_order':\s*(True|False)/.exec(header);
  const shape = /'shape':\s*\(([^)]*)\)/.exec(header);
  if (!descr || !fortran || !shape) die(`${file}: malformed .npy header ${header}`);
  if (descr[1] !== '<f4') die(`${file}: dtype ${descr[1]}, expected <f4 (float32)`);
  if (fortran[1] === 'True') die(`${file}: Fortran order is not supported`);
  const dims = shape[1].split(',').map(s => s.trim()).filter(s => s.length).map(Number);
  const count = dims.reduce((x, y) => x * y, 1);
  const off = hstart + hlen;
  if (buf.length - off !== 4 * count) die(`${file}: ${buf.length - off} data bytes for shape ${dims}`);
  const data = new Float32Array(count);
  for (let i = 0; i < count; ++i) data[i] = buf.readFloatLE(off + 4 * i);
  return {dims, data};
}

function writeNpy(file, dims, data) {
  let header = `{'descr': '<f4', 'fortran_order': False, 'shape': (${dims.join(', ')}${dims.length === 1 ? ',' : ''}), }`;
  const total = 10 + header.length + 1;
  header += ' '.repeat((64 - (total % 64)) % 64) + '\n';
  const head = Buffer.alloc(10);
  head.write('\x93NUMPY', 0, 'latin1');
  head[6] = 1;
  head[7] = 0;
  head.writeUInt16LE(header.length, 8);
  const body = Buffer.alloc(4 * data.length);
  for (let i = 0; i < data.length; ++i) body.writeFloatLE(data[i], 4 * i);
  const tmp = `${file}.tmp-${process.pid}`;
  fs.writeFileSync(tmp, Buffer.concat([head, Buffer.from(header, 'latin1'), body]));
  fs.renameSync(tmp, file);  // atomic: readers never see a partial file
}

async function main() {
  const a = parseArgs(process.argv.slice(2));
  let ort;
  try {
    ort = require('onnxruntime-node');
  } catch (e) {
    die(`cannot load onnxruntime-node (set NODE_PATH to its node_modules): ${e.message}`);
  }
  const x = readNpy(a.input);
  const t0 = process.hrtime.bigint();
  const session = await ort.InferenceSession.create(a.model, {
    intraOpNumThreads: a.threads, interOpNumThreads: 1, executionMode: 'sequential',
    graphOptimizationLevel: 'all'});
  const loadMs = Number(process.hrtime.bigint() - t0) / 1e6;
  const feeds = {[session.inputNames[0]]: new ort.Tensor('float32', x.data, x.dims)};
  const outName = a.outputName || session.outputNames[0];
  if (!session.outputNames.includes(outName)) die(`${a.model}: no output ${outName} (has ${session.outputNames})`);
  if (a.bench) {
    for (let i = 0; i < a.warmup; ++i) await session.run(feeds);
    const runs = [], cpu = [];
    for (let i = 0; i < a.bench; ++i) {
      const c = process.cpuUsage();
      const s = process.hrtime.bigint();
      await session.run(feeds);
      runs.push(Number(process.hrtime.bigint() - s) / 1e6);
      const d = process.cpuUsage(c);
      cpu.push((d.user + d.system) / 1e3);  // all threads of the process, ms
    }
    process.stdout.write(JSON.stringify({load_ms: loadMs, threads: a.threads, run_ms: runs, cpu_ms: cpu}) + '\n');
    return;
  }
  const out = (await session.run(feeds))[outName];
  writeNpy(a.output, out.dims, out.data);
}

main().catch(e => die(e.stack || String(e)));
