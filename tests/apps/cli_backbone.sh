#!/usr/bin/env bash
# The pretrained backbone from the CLI: train and estimate with --backbone mobilenetv2 on a small
# appearance-varied SynthChairs set with its reference chairs, the identity recorded in the mesh,
# another backbone refused. Needs the model scripts/fetch_models writes (the ctest fixture).
set -euo pipefail
dinemo="$1"; work="$2"; models="$3"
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
echo "cli_backbone: all checks passed"
