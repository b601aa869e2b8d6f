#!/usr/bin/env bash
# Backbones from the CLI: train and estimate with --backbone mobilenetv2 on a small
# appearance-varied SynthChairs set with its reference chairs, the identity recorded in the mesh,
# another backbone refused; then --backbone onnx: with the sidecar scripts/export_dinov2_onnx.py
# writes. Needs the models of the ctest fixtures (scripts/fetch_models, tests/onnx/make_models.py).
set -euo pipefail
dinemo="$1"; work="$2"; models="$3"; onnx_models="${4:-}"
rm -rf "$work"; mkdir -p "$work"; cd "$work"
py=/usr/bin/python3
fail() { echo "cli_backbone: FAIL: $*" >&2; exit 1; }
if [ ! -f "$models/mobilenet_v2/model.json" ]; then
  echo "*** SKIPPED: $models/mobilenet_v2/model.json is absent (scripts/fetch_models could not run) ***"
  exit 0
fi
export DINEMO_MODELS_DIR="$models"
"$dinemo" synth-chairs --out chairs --count 6 --seed 4 --level L0 --appearance varied --pairs 3 > /dev/null
"$dinemo" train --dataset chairs --reference chairs/reference_chair_0.glb chairs/reference_chair_1.glb \
  --backbone mobilenetv2 --out model --epochs 1 --batch 3 > train.txt 2>&1 || fail "train: $(cat train.txt)"
$py - <<'PY' || fail "train.json"
import json
m = json.load(open("model/train.json"))
assert m["backbone"].startswith("tfjs:mobilenet_v2@") and ":layers=block_5_add,block_12_add,block_15_add:scale=2" in m["backbone"], m
assert m["feature_dim"] == 32 + 96 + 160, m
assert m["template_views"] == 2 * 36, m  # two references x 12 azimuths x 3 elevations
assert m["category"] == "reference_chair_0", m
PY
"$dinemo" estimate --dataset chairs --mesh model/neural_mesh.glb --backbone mobilenetv2 --out p.jsonl > /dev/null \
  || fail "estimate with the training backbone"
[ "$(wc -l < p.jsonl)" -eq 6 ] || fail "6 predictions expected: $(cat p.jsonl)"
if "$dinemo" estimate --dataset chairs --mesh model/neural_mesh.glb --out q.jsonl 2> err.txt; then
  fail "classical features accepted for a MobileNetV2 mesh"
fi
grep -q "trained on backbone 'tfjs:mobilenet_v2@" err.txt || fail "mismatch message: $(cat err.txt)"
"$dinemo" correspond --dataset chairs --mesh model/neural_mesh.glb --backbone mobilenetv2 --draw 0 --out corr \
  > corr.txt || fail "correspond: $(cat corr.txt)"
grep -q "neural mesh (pose of both images)" corr.txt || fail "correspond table: $(cat corr.txt)"
# ONNX: a seeded tiny DINOv2 at 56 x 56 (stride 14: 4 x 4 features), on 56 x 56 images.
if [ -n "$onnx_models" ] && [ -f "$onnx_models/tiny_56x56.onnx.json" ]; then
  tiny="$onnx_models/tiny_56x56.onnx"
  "$dinemo" synth-chairs --out small --count 4 --seed 5 --height 56 --width 56 --focal 262 --pairs 0 > /dev/null
  "$dinemo" train --dataset small --reference small/reference_chair_0.glb --backbone "onnx:$tiny" --out onnx_model \
    --epochs 1 --batch 2 > onnx_train.txt 2>&1 || fail "onnx train: $(cat onnx_train.txt)"
  grep -q '"backbone": "onnx:tiny_56x56.onnx@[0-9a-f]\{16\}:input=56x56:stride=14:dim=64:config@' onnx_model/train.json \
    || fail "onnx identity: $(cat onnx_model/train.json)"
  "$dinemo" estimate --dataset small --mesh onnx_model/neural_mesh.glb --backbone "onnx:$tiny" --out o.jsonl > /dev/null \
    || fail "onnx estimate"
  # The preprocessing given inline on the command line: the same features, another identity suffix.
  "$dinemo" estimate --dataset small --mesh onnx_model/neural_mesh.glb --backbone "onnx:$tiny" --allow-backbone-mismatch \
    --backbone-config '{"input": [56, 56], "stride": 14}' --out o2.jsonl > /dev/null || fail "inline --backbone-config"
  printf '{"input": [56, 56], "colour": "RGB"}\n' > bad.json
  if "$dinemo" estimate --dataset small --mesh onnx_model/neural_mesh.glb --backbone "onnx:$tiny" \
    --backbone-config bad.json --out o.jsonl 2> err.txt; then fail "unknown sidecar key accepted"; fi
  grep -q "bad.json: unknown key 'colour'" err.txt || fail "sidecar message: $(cat err.txt)"
  if "$dinemo" estimate --dataset small --mesh onnx_model/neural_mesh.glb --backbone "onnx:$work/none.onnx" \
    --out o.jsonl 2> err.txt; then fail "missing onnx accepted"; fi
  grep -q "none.onnx is not a file" err.txt || fail "missing onnx message: $(cat err.txt)"
else
  echo "*** SKIPPED: the ONNX part: $onnx_models/tiny_56x56.onnx.json is absent (tests/onnx/make_models.py did not run) ***"
  exit 0
fi
echo "cli_backbone: all checks passed"
