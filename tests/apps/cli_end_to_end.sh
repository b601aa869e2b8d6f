#!/usr/bin/env bash
# cli_end_to_end.sh DINEMO WORKDIR DATADIR: drives the CLI like a user and checks its outputs.
set -euo pipefail
dinemo="$1"; work="$2"; data="$3"
rm -rf "$work"; mkdir -p "$work"; cd "$work"
fail() { echo "FAIL: $*" >&2; exit 1; }
py=/usr/bin/python3

# template + info: NeMo's car cuboid.
"$dinemo" template --car --out car.glb > template.txt
grep -q "grid (10, 24, 8): 1024 vertices, 1724 faces" template.txt || fail "template summary: $(cat template.txt)"
"$dinemo" info car.glb --json > info.json
$py -c "import json,sys; d=json.load(open('info.json')); sys.exit(0 if d['vertices']==1024 and d['faces']==1724 else 1)" \
  || fail "info counts"
"$dinemo" template --car --out car.off > /dev/null
"$dinemo" info car.off | grep -q "1024 vertices, 1724 faces" || fail "info of the OFF"

# Errors: non-zero exit, one line naming the field, no output file left behind.
if "$dinemo" template --box 1,2,3 --out bad.off 2> err.txt; then fail "bad --box accepted"; fi
[ "$(wc -l < err.txt)" -eq 1 ] || fail "error is not one line: $(cat err.txt)"
grep -q -- "--box" err.txt || fail "error does not name --box: $(cat err.txt)"
[ ! -e bad.off ] || fail "bad.off was written"
if "$dinemo" template --box 0,0,0,1,1,-1 --out bad.off 2> err.txt; then fail "inverted box accepted"; fi
grep -q "positive extent" err.txt || fail "inverted box message: $(cat err.txt)"
printf 'OFF\n3 1 0\n0 0 0\n1 0 0\n' > truncated.off
if "$dinemo" info truncated.off 2> err.txt; then fail "truncated OFF accepted"; fi
grep -q "truncated.off" err.txt || fail "error does not name the file: $(cat err.txt)"

# project: the PASCAL3D+ sample, when the reference data is there.
if [ -f "$data/pascal3d-sample/car.off" ]; then
  "$dinemo" project --mesh "$data/pascal3d-sample/car.off" --annotation "$data/pascal3d-sample/car_annotation.json" \
    --no-points --out proj.json
  ANN="$data/pascal3d-sample/car_annotation.json" $py - <<'PY' || fail "project bbox"
import json
b = json.load(open("proj.json"))["bbox"]
# docs/method.md §2: about (43, 91)-(473, 256), within 20 px of the annotated (45, 87)-(490, 246).
ann = [45.4, 86.7, 490.1, 245.5]
assert all(abs(x - y) <= 20 for x, y in zip(b, ann)), b
assert abs(b[0] - 43) < 1 and abs(b[3] - 256) < 1, b
a = json.load(open(__import__("os").environ["ANN"]))
a["distance"] = 0
json.dump(a, open("distance0.json", "w"))
PY
  # One validation for every reader of a viewpoint: project refuses what render refuses.
  if "$dinemo" project --mesh "$data/pascal3d-sample/car.off" --annotation distance0.json 2> err.txt > /dev/null; then
    fail "project accepted distance 0"
  fi
  grep -q "distance0.json: 'distance' must be > 0, got 0" err.txt || fail "distance 0 message: $(cat err.txt)"
else
  echo "*** SKIPPED project check: $data/pascal3d-sample is absent ***"
fi

# synth-features -> estimate -> evaluate on a small seeded dataset.
"$dinemo" synth-features --out ds --count 4 --level all --seed 7 > /dev/null
"$dinemo" estimate --dataset ds --out preds.jsonl > /dev/null
[ "$(wc -l < preds.jsonl)" -eq 16 ] || fail "expected 16 predictions"
"$dinemo" evaluate --predictions preds.jsonl --annotations ds --out eval --no-plot > eval.txt
grep -q "| all | 16 |" eval.txt || fail "evaluate table: $(cat eval.txt)"
$py - <<'PY' || fail "evaluation accuracy"
import csv
rows = {r["level"]: r for r in csv.DictReader(open("eval/metrics.csv"))}
# Noise-level synthetic data without occlusion must be solved.
assert float(rows["L0"]["acc_pi_6"]) >= 0.75, rows["L0"]
PY
# Without masks: the clamped vertex-score gain (default) and --linear-gain must give different poses
# on some image (the flag reaches the estimator).
"$dinemo" estimate --dataset ds --no-mask --out nomask_clamped.jsonl > /dev/null
"$dinemo" estimate --dataset ds --no-mask --linear-gain --out nomask_linear.jsonl > /dev/null
$py - <<'PY' || fail "--linear-gain changed nothing"
import json
a = [json.loads(l) for l in open("nomask_clamped.jsonl")]
b = [json.loads(l) for l in open("nomask_linear.jsonl")]
assert len(a) == len(b) == 16
assert any(abs(x["azimuth_deg"] - y["azimuth_deg"]) > 1e-6 or abs(x["distance"] - y["distance"]) > 1e-6 for x, y in zip(a, b))
PY
# --descent runs only with a mask: asked for without one, the estimates are those without it and a
# warning says so; with the masks it runs and no warning is given.
"$dinemo" estimate --dataset ds --no-mask --descent 8 --out nomask_descent.jsonl > /dev/null 2> err.txt
grep -q "warning: --descent runs only with a mask, and 16 of 16 inputs have none (--no-mask)" err.txt ||
  fail "--descent without masks warning: $(cat err.txt)"
[ "$(sed 's/"time_ms":[^,}]*//' nomask_clamped.jsonl)" = "$(sed 's/"time_ms":[^,}]*//' nomask_descent.jsonl)" ] ||
  fail "--descent changed estimates without masks"
"$dinemo" estimate --dataset ds --descent 8 --probe 0 --out descent.jsonl > /dev/null 2> err.txt
if grep -q "descent" err.txt; then fail "--descent with masks warned: $(cat err.txt)"; fi
[ "$(wc -l < descent.jsonl)" -eq 16 ] || fail "expected 16 predictions with --descent"
# So does --polish-silhouette; with the masks it runs and no warning is given.
"$dinemo" estimate --dataset ds --no-mask --polish-silhouette --out nomask_silhouette.jsonl > /dev/null 2> err.txt
grep -q "warning: --polish-silhouette runs only with a mask, and 16 of 16 inputs have none (--no-mask)" err.txt ||
  fail "--polish-silhouette without masks warning: $(cat err.txt)"
[ "$(sed 's/"time_ms":[^,}]*//' nomask_clamped.jsonl)" = "$(sed 's/"time_ms":[^,}]*//' nomask_silhouette.jsonl)" ] ||
  fail "--polish-silhouette changed estimates without masks"
"$dinemo" estimate --dataset ds --polish-silhouette --out silhouette.jsonl > /dev/null 2> err.txt
if grep -q "silhouette" err.txt; then fail "--polish-silhouette with masks warned: $(cat err.txt)"; fi
[ "$(wc -l < silhouette.jsonl)" -eq 16 ] || fail "expected 16 predictions with --polish-silhouette"
# One image from a .npy with an explicit camera.
"$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --mask ds/masks/0000.png \
  --camera 375,375,42,16 > one.jsonl
grep -q '"id":"0000"' one.jsonl || fail "single-image estimate: $(cat one.jsonl)"
grep -q '"status":"ok"' one.jsonl || fail "single-image status: $(cat one.jsonl)"
# --camera is fx,fy,cx,cy[,W,H] in every command: a size, when given, must be the input's.
"$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --mask ds/masks/0000.png \
  --camera 375,375,42,16,84,32 > one_sized.jsonl
[ "$(sed 's/"time_ms":[^,}]*//' one.jsonl)" = "$(sed 's/"time_ms":[^,}]*//' one_sized.jsonl)" ] ||
  fail "a camera with the map's size gave another estimate: $(cat one.jsonl one_sized.jsonl)"
if "$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera 375,375,42,16,80,32 \
  > /dev/null 2> err.txt; then fail "a camera of another size than the map accepted"; fi
grep -q "estimate --camera" err.txt || fail "camera size message: $(cat err.txt)"
if "$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera 375,375,42 \
  > /dev/null 2> err.txt; then fail "a camera of 3 numbers accepted"; fi
grep -q "expected fx,fy,cx,cy or fx,fy,cx,cy,W,H, got 3" err.txt || fail "camera count message: $(cat err.txt)"
if "$dinemo" render --mesh ds/mesh.off --azimuth 1 --camera 375,375,42,16 --out render_nosize 2> err.txt; then
  fail "render without an image size accepted"; fi
grep -q "has no size; give fx,fy,cx,cy,W,H" err.txt || fail "render size message: $(cat err.txt)"
# Degenerate inputs are flagged and named, not reported as confident poses: an all-black mask and
# a principal point far outside the image.
$py -c "import zlib, struct
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d))
raw = b''.join(b'\0' + b'\0' * 84 for _ in range(32))
open('black.png', 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 84, 32, 8, 0, 0, 0, 0))
                               + chunk(b'IDAT', zlib.compress(raw)) + chunk(b'IEND', b''))"
"$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --mask black.png \
  --camera 375,375,42,16 > black.jsonl 2> err.txt || fail "estimate with a black mask failed: $(cat err.txt)"
grep -q '"status":"no_foreground"' black.jsonl || fail "black mask status: $(cat black.jsonl)"
grep -q "0000: no_foreground: the inputs do not determine the pose" err.txt || fail "black mask warning: $(cat err.txt)"
"$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera 375,375,4200,16 \
  > far.jsonl 2> err.txt || fail "estimate with a far principal point failed: $(cat err.txt)"
grep -q '"status":"outside_view"' far.jsonl || fail "far principal point status: $(cat far.jsonl)"
# neural-mesh assembles the same neural mesh from the dataset's plain arrays.
"$dinemo" neural-mesh --mesh ds/mesh.off --features ds/vertex_features.npy --background ds/background_features.npy \
  --category car --out nm.glb > /dev/null
"$dinemo" info nm.glb | grep -q "feature dim 128" || fail "neural-mesh feature dim"
# A neural mesh with a defect in its extras is an error, not a plain mesh.
"$dinemo" neural-mesh --mesh ds/mesh.off --features ds/vertex_features.npy --background ds/background_features.npy \
  --category car --out nm_text.gltf > /dev/null
sed 's/"feature_dim": 128/"feature_dim": 129/' nm_text.gltf > nm_bad_dim.gltf
if "$dinemo" info nm_bad_dim.gltf > /dev/null 2> err.txt; then fail "info read a damaged neural mesh as a plain mesh"; fi
grep -q "nm_bad_dim.gltf: feature_dim 129 and num_feature_attributes 32 are inconsistent" err.txt ||
  fail "damaged neural mesh message: $(cat err.txt)"
# A background bank of another dimension is blamed on its own file.
$py -c "import numpy as np; np.save('bg_d5.npy', np.zeros((3, 5), np.float32) + 0.5)"
if "$dinemo" neural-mesh --mesh ds/mesh.off --features ds/vertex_features.npy --background bg_d5.npy \
  --out nm_bad.glb 2> err.txt; then fail "a background bank of D = 5 accepted"; fi
grep -q "bg_d5.npy: background features have D = 5 but the vertex features of ds/vertex_features.npy have D = 128" err.txt ||
  fail "background dimension message: $(cat err.txt)"
# A zero row is blamed on the file it came from, with and without --normalize.
$py -c "
import numpy as np
b = np.load('ds/background_features.npy'); b[3] = 0; np.save('bg_zero.npy', b)
v = np.load('ds/vertex_features.npy'); v[5] = 0; np.save('vf_zero.npy', v)"
for normalize in "" "--normalize"; do
  # shellcheck disable=SC2086  # an empty flag is no argument
  if "$dinemo" neural-mesh --mesh ds/mesh.off --features ds/vertex_features.npy --background bg_zero.npy $normalize \
    --out nm_bad.glb 2> err.txt; then fail "a zero background row accepted ($normalize)"; fi
  grep -q "bg_zero.npy: background_features row 3" err.txt || fail "zero background row ($normalize): $(cat err.txt)"
  # shellcheck disable=SC2086
  if "$dinemo" neural-mesh --mesh ds/mesh.off --features vf_zero.npy --background ds/background_features.npy $normalize \
    --out nm_bad.glb 2> err.txt; then fail "a zero vertex row accepted ($normalize)"; fi
  grep -q "vf_zero.npy: vertex_features row 5" err.txt || fail "zero vertex row ($normalize): $(cat err.txt)"
done
if "$dinemo" estimate --dataset ds --likelihood bogus 2> err.txt; then fail "bad --likelihood accepted"; fi
grep -q -- "--likelihood" err.txt || fail "likelihood message: $(cat err.txt)"
# Numeric checks name the flag and the rule, never a bound of 309 digits, and refuse NaN.
if "$dinemo" train --dataset ds --lr -1 --out lr_bad 2> err.txt; then fail "--lr -1 accepted"; fi
grep -q -- "--lr: must be > 0, got -1" err.txt || fail "--lr message: $(cat err.txt)"
if "$dinemo" train --dataset ds --lr nan --out lr_bad 2> err.txt; then fail "--lr nan accepted"; fi
grep -q -- "--lr: 'nan' is not a finite number" err.txt || fail "--lr nan message: $(cat err.txt)"
# train: on a SynthCars folder (labels measured against the truth), then on a plain folder of the
# same images without annotations.jsonl (resized, masks by file stem, no truth).
"$dinemo" synth-cars --out cars --count 6 --seed 3 --level L0 > /dev/null
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out model --labels bidirectional --epochs 1 \
  --batch 3 > train.txt 2>&1 || fail "train: $(cat train.txt)"
grep -q "orientation vote (12 azimuth bins)" train.txt || fail "train report: $(cat train.txt)"
# A learning rate that makes the features overflow is named, and leaves no model.
if "$dinemo" train --dataset cars --reference cars/reference_car.glb --out diverged --labels raw --epochs 1 \
  --lr 1e30 2> err.txt > /dev/null; then fail "a diverging --lr trained"; fi
grep -q "training diverged at step 0 (epoch 0): the features became infinite or NaN; lower the learning rate" \
  err.txt || fail "divergence message: $(cat err.txt)"
[ ! -e diverged ] || fail "a diverged train left its --out folder"
grep -q "mirror-completed labels: " train.txt || fail "train report (mirror): $(cat train.txt)"
mkdir -p plain/masks
cp cars/images/*.png plain/
cp cars/masks/*.png plain/masks/
"$dinemo" train --dataset plain --reference cars/reference_car.glb --out plain_model --labels raw --epochs 1 \
  --batch 3 --size 168,64 > plain.txt 2>&1 || fail "plain-folder train: $(cat plain.txt)"
$py - <<'PY' || fail "train outputs"
import json
m = json.load(open("model/train.json"))
assert m["images"] == 6 and m["orientation_vote"]["images"] == 6, m
assert 0 < m["pseudo_labels_within_8px"]["bidirectional"] <= 1, m
assert m["mirror_completed_labels"]["per_image"] > 0 and 0 <= m["mirror_completed_labels"]["within_8px"] <= 1, m
p = json.load(open("plain_model/train.json"))
assert p["images"] == 6 and "pseudo_labels_within_8px" not in p, p
assert open("plain_model/neural_mesh.glb", "rb").read(4) == b"glTF"
rows = open("plain_model/loss.csv").read().splitlines()
assert rows[0].startswith("step,epoch,loss") and len(rows) == 3, rows
PY
if "$dinemo" train --dataset plain --reference cars/reference_car.glb --out bad_model --labels oracle --epochs 1 \
  2> err.txt; then fail "oracle without poses accepted"; fi
grep -q "needs the true pose" err.txt || fail "oracle message: $(cat err.txt)"
if "$dinemo" train --dataset plain --reference cars/reference_car.glb --out bad_model --size 100 2> err.txt; then
  fail "bad --size accepted"
fi
grep -q -- "--size" err.txt || fail "size message: $(cat err.txt)"
[ ! -e bad_model ] || fail "a failed train left its new --out folder behind"
# Bad input costs no previous model: --force empties --out only when training starts.
if "$dinemo" train --dataset plain --reference cars/reference_car.glb --out plain_model --force --size 100 \
  2> err.txt; then fail "bad --size accepted with --force"; fi
[ -f plain_model/neural_mesh.glb ] || fail "a failed train --force deleted the previous model"
if "$dinemo" train --dataset plain --reference cars/reference_car.glb --out plain_model --force --resume \
  2> err.txt; then fail "train --resume --force accepted"; fi
grep -Eq -- "--(force|resume) excludes --(resume|force)" err.txt || fail "--resume --force message: $(cat err.txt)"
# All-black masks leave no candidate pixel: refused by name, not trained silently.
mkdir -p black_masks/masks && cp cars/images/*.png black_masks/
for m in cars/masks/*.png; do cp black.png "black_masks/masks/$(basename "$m")"; done
if "$dinemo" train --dataset black_masks --reference cars/reference_car.glb --out black_model --labels raw \
  --epochs 1 --size 168,64 2> err.txt; then fail "train with all-black masks accepted"; fi
grep -q "the masks of all 6 images have no object pixel at the feature maps' resolution (the first: '0000')" err.txt \
  || fail "black-mask train message: $(cat err.txt)"
[ ! -e black_model ] || fail "a failed train left its new --out folder behind"
# One black mask among them: trained, with a warning naming it.
cp -r plain one_black && cp black.png one_black/masks/0002.png
"$dinemo" train --dataset one_black --reference cars/reference_car.glb --out one_black_model --labels raw \
  --epochs 1 --size 168,64 > /dev/null 2> err.txt || fail "train with one black mask: $(cat err.txt)"
grep -q "warning: train: 1 of 6 images have no object pixel in their mask .* (the first: '0002'); they add no labels" \
  err.txt || fail "one-black-mask warning: $(cat err.txt)"
# Neither CAD model nor template: refused. A template alone: trained with a warning.
if "$dinemo" train --dataset cars --out bad_model --epochs 1 2> err.txt; then fail "train without --reference accepted"; fi
grep -q -- "--reference" err.txt || fail "reference message: $(cat err.txt)"
"$dinemo" template --car --out car_cuboid.off > /dev/null
"$dinemo" train --dataset cars --template car_cuboid.off --out cuboid_model --labels baseline > cuboid.txt 2>&1 \
  || fail "template-only train: $(cat cuboid.txt)"
grep -q "warning: train: no --reference" cuboid.txt || fail "template-only warning: $(cat cuboid.txt)"
# Records without pose fields train (unlabeled); the oracle then names the record.
$py - <<'PY' || fail "pose-less annotations"
import json
rows = [json.loads(l) for l in open("cars/annotations.jsonl")]
with open("cars/unlabeled.jsonl", "w") as f:
    for r in rows:
        for k in ("azimuth", "elevation", "theta", "distance"):
            r.pop(k)
        f.write(json.dumps(r) + "\n")
PY
mkdir -p unlabeled && cp -r cars/images cars/masks unlabeled/ && mv cars/unlabeled.jsonl unlabeled/annotations.jsonl
"$dinemo" train --dataset unlabeled --reference cars/reference_car.glb --out unlabeled_model --epochs 1 --batch 3 \
  > unlabeled.txt 2>&1 || fail "pose-less train: $(cat unlabeled.txt)"
if grep -q "pseudo-labels within 8 px" unlabeled.txt; then fail "label quality reported without poses"; fi
grep -q "note: the records have no poses" unlabeled.txt || fail "no note on the skipped label quality: $(cat unlabeled.txt)"
if "$dinemo" train --dataset unlabeled --reference cars/reference_car.glb --out bad_model --labels oracle \
  --epochs 1 2> err.txt; then fail "oracle on pose-less records accepted"; fi
grep -q "needs the true pose of image '0000'" err.txt || fail "pose-less oracle message: $(cat err.txt)"
# The backbone's identity travels with the model: features of another backbone are refused by
# name unless overridden (a same-length edit of the recorded identity stands in for another one).
$py - <<'PY' || fail "backbone identity"
import json, struct
b = open("model/neural_mesh.glb", "rb").read()
n = struct.unpack("<I", b[12:16])[0]
doc = json.loads(b[20:20 + n])
assert doc["meshes"][0]["extras"]["dinemo"]["backbone"] == "classical:stride=8:dim=128", doc["meshes"][0]["extras"]
open("other_backbone.glb", "wb").write(b.replace(b"classical:stride=8:dim=128", b"classical:stride=8:dim=999"))
PY
if "$dinemo" estimate --mesh other_backbone.glb --image cars/images/0000.png --camera 3000,3000,168,64 \
  2> err.txt > /dev/null; then fail "backbone mismatch accepted"; fi
grep -q "trained on backbone 'classical:stride=8:dim=999' but the features come from 'classical:stride=8:dim=128'" \
  err.txt || fail "backbone mismatch message: $(cat err.txt)"
"$dinemo" estimate --mesh other_backbone.glb --image cars/images/0000.png --camera 3000,3000,168,64 \
  --allow-backbone-mismatch > /dev/null || fail "--allow-backbone-mismatch refused"
if "$dinemo" estimate --mesh model/neural_mesh.glb --image cars/images/0000.png --camera 3000,3000,168,64 \
  --backbone nosuch 2> err.txt > /dev/null; then fail "unknown backbone accepted"; fi
grep -q "unknown backbone 'nosuch'" err.txt || fail "unknown backbone message: $(cat err.txt)"
# Resource limits, checked before the allocation: template vertices, render size, image size, record size.
if "$dinemo" template --car --vertices 1000000000 --out big.off 2> err.txt; then fail "a billion vertices accepted"; fi
grep -q -- "--vertices: must be an integer in \[8, 1000000\]" err.txt || fail "vertices message: $(cat err.txt)"
if "$dinemo" render --mesh car_cuboid.off --azimuth 0.5 --elevation 0.2 --distance 5 \
  --camera 3000,3000,10000,10000,20000,20000 --out big_render 2> err.txt; then fail "a 20000^2 render accepted"; fi
grep -q "20000x20000 pixels is more than --max-pixels 67108864" err.txt || fail "render size message: $(cat err.txt)"
# The cap is the user's to move: a 64 x 64 camera under --max-pixels 4000 is refused by the flag.
if "$dinemo" render --mesh car_cuboid.off --azimuth 0.5 --distance 5 --camera 300,300,32,32,64,64 --max-pixels 4000 \
  --out small_cap 2> err.txt; then fail "--max-pixels ignored"; fi
grep -q "64x64 pixels is more than --max-pixels 4000" err.txt || fail "--max-pixels message: $(cat err.txt)"
$py - <<'PY' || fail "bomb files"
import struct, zlib
# A PNG header declaring 16000 x 16000 with a tiny (invalid) body: refused from the header.
def chunk(t, d):
    return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
ihdr = struct.pack(">IIBBBBB", 16000, 16000, 8, 2, 0, 0, 0)
open("bomb.png", "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
import os
os.makedirs("longline", exist_ok=True)
open("longline/annotations.jsonl", "w").write('{"id": "x", "image": "a.png", "pad": "' + "x" * (2 << 20) + '"}\n')
PY
if "$dinemo" estimate --mesh model/neural_mesh.glb --image bomb.png --camera 3000,3000,168,64 2> err.txt; then
  fail "a 16000^2 PNG accepted"
fi
grep -q "bomb.png: image size 16000x16000 is out of range" err.txt || fail "PNG bomb message: $(cat err.txt)"
if "$dinemo" estimate --dataset longline --mesh model/neural_mesh.glb 2> err.txt; then fail "2 MiB record accepted"; fi
grep -q "annotations.jsonl line 1: longer than the limit jsonl_line_bytes = 1048576 bytes" err.txt || fail "long record message: $(cat err.txt)"
# The limits can be changed by name, before or after the command: the 2 MiB record passes the raised
# limit (and is then a record without a features file), a small image fails a lowered one.
if "$dinemo" --reader-limit jsonl_line_bytes=4194304 estimate --dataset longline --mesh model/neural_mesh.glb 2> err.txt; then
  fail "a record without features estimated"
fi
if grep -q "longer than the limit" err.txt; then fail "--reader-limit jsonl_line_bytes not applied: $(cat err.txt)"; fi
if "$dinemo" estimate --reader-limit image_pixels=1000 --mesh model/neural_mesh.glb --image cars/images/0000.png \
  --camera 3000,3000,168,64 2> err.txt; then fail "--reader-limit image_pixels=1000 not applied"; fi
grep -q "the limit image_pixels is 1000" err.txt || fail "lowered limit message: $(cat err.txt)"
if "$dinemo" --reader-limit image_pixels=0 info car_cuboid.off 2> err.txt; then fail "--reader-limit image_pixels=0 accepted"; fi
grep -q "limit image_pixels must be in \[1, 2^62\], got 0" err.txt || fail "--reader-limit range message: $(cat err.txt)"
# A 128 MiB line is refused after its first MiB: the reader's memory does not grow with the line.
$py - "$dinemo" <<'PY' || fail "a long line is read whole"
import os, resource, subprocess, sys
os.makedirs("hugeline", exist_ok=True)
with open("hugeline/annotations.jsonl", "wb") as f:
    f.write(b'{"id": "')  # in blocks: the child's peak RSS must not include this process's pages
    for _ in range(128):
        f.write(b"x" * (1 << 20))
    f.write(b'"}\n')
r = subprocess.run([sys.argv[1], "evaluate", "--predictions", "hugeline/annotations.jsonl", "--annotations",
                    "hugeline"], capture_output=True, text=True)
os.remove("hugeline/annotations.jsonl")
peak_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
assert r.returncode != 0 and "line 1: longer than the limit" in r.stderr, r.stderr
assert peak_mib < 128, f"peak RSS {peak_mib:.0f} MiB reading a 128 MiB line"
PY
# The output target is checked before the work: a folder as --out fails at once, no pose computed.
mkdir -p out_is_a_folder
if "$dinemo" estimate --dataset ds --out out_is_a_folder > est.txt 2> err.txt; then fail "a folder as --out accepted"; fi
grep -q -- "--out: out_is_a_folder is a folder, not a file" err.txt || fail "--out folder message: $(cat err.txt)"
if grep -q "estimate \[" err.txt; then fail "poses were computed before the --out check: $(cat err.txt)"; fi
# --threads 0 means every core for train too.
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out threads0 --labels raw --epochs 1 --batch 3 \
  --threads 0 > /dev/null 2>&1 || fail "train --threads 0 refused"
# Counts and seeds out of range are refused, not taken as "all", the default or 2^64 - 1.
for bad in "synth-cars --out neg --count 2 --pairs -3" "synth-cars --out neg --count 2 --seed -1" \
           "synth-cars --out neg --count 2 --seed 18446744073709551616" \
           "synth-features --out neg --count 2 --seed 9007199254740993" \
           "estimate --dataset ds --limit 0" "train --dataset cars --out neg --seed -1"; do
  # shellcheck disable=SC2086  # the arguments are several words
  if "$dinemo" $bad > /dev/null 2> err.txt; then fail "accepted: dinemo $bad"; fi
  grep -q -- "--pairs\|--seed\|--limit" err.txt || fail "message of 'dinemo $bad' names no option: $(cat err.txt)"
done
[ ! -e neg ] || fail "a refused synth-cars wrote its folder"
# Predictions name their units: a file with bare angles (degrees or radians?) is refused by name.
printf '{"id": "0000", "azimuth": 1.2, "elevation": 0.1, "theta": 0}\n' > bare.jsonl
if "$dinemo" evaluate --predictions bare.jsonl --annotations ds > /dev/null 2> err.txt; then fail "unitless angles scored"; fi
grep -q "bare.jsonl:1: field 'azimuth' has no unit" err.txt || fail "unit message: $(cat err.txt)"
# A command owns its output folder: a used one is refused, --force replaces it (stale files
# gone), and a folder that is not such an output is never deleted.
"$dinemo" synth-cars --out owned --count 1 --pairs 0 > /dev/null
touch owned/stale.png
if "$dinemo" synth-cars --out owned --count 1 --pairs 0 > /dev/null 2> err.txt; then fail "synth-cars into a used folder"; fi
grep -q "synth-cars --out: owned is not empty" err.txt || fail "used folder message: $(cat err.txt)"
"$dinemo" synth-cars --out owned --count 1 --pairs 0 --force > /dev/null || fail "synth-cars --force"
[ ! -e owned/stale.png ] || fail "--force left a stale file"
mkdir -p notours && touch notours/keep.txt
if "$dinemo" synth-features --out notours --count 1 --force > /dev/null 2> err.txt; then fail "--force deleted a foreign folder"; fi
[ -f notours/keep.txt ] || fail "a foreign folder was touched"
if "$dinemo" train --dataset cars --reference cars/reference_car.glb --out threads0 --labels raw --epochs 1 \
  > /dev/null 2> err.txt; then fail "train into a used folder without --resume"; fi
grep -q "train --out: threads0 is not empty" err.txt || fail "train used folder message: $(cat err.txt)"
# --epochs 0 trains nothing: no loss curve and no temporary left behind (gnuplot was blamed);
# a folder whose name has a quote still gets its curve (gnuplot runs without a shell).
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out epochs0 --labels raw --epochs 0 > out.txt \
  || fail "train --epochs 0: $(cat out.txt)"
[ -z "$(find epochs0 -name '.*')" ] || fail "train --epochs 0 left $(find epochs0 -name '.*')"
grep -q "no loss curve" out.txt || fail "--epochs 0 message: $(cat out.txt)"
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out "it's" --labels raw --epochs 1 --batch 3 \
  > /dev/null || fail "train into a folder named with a quote"
[ -s "it's/loss.png" ] || fail "no loss curve in a folder named with a quote"
# --resume continues only the run that wrote the checkpoint: other settings, or an epoch edited
# in checkpoint.json, are refused by name; the same settings resume.
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out resumed --labels raw --epochs 1 --batch 3 \
  > /dev/null || fail "train for the resume checks"
if "$dinemo" train --dataset cars --reference cars/reference_car.glb --out resumed --labels bidirectional --epochs 2 \
  --batch 3 --resume > /dev/null 2> err.txt; then fail "resume with other --labels accepted"; fi
grep -q "was made with --labels 'raw', this run has 'bidirectional'" err.txt || fail "resume labels message: $(cat err.txt)"
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out resumed --labels raw --epochs 2 --batch 3 \
  --resume > out.txt || fail "resume with the same settings: $(cat out.txt)"
grep -q "resuming after epoch 1" out.txt || fail "resume message: $(cat out.txt)"
$py -c "import json; p = 'resumed/checkpoint.json'; d = json.load(open(p)); d['epoch'] = 1; json.dump(d, open(p, 'w'))"
if "$dinemo" train --dataset cars --reference cars/reference_car.glb --out resumed --labels raw --epochs 3 --batch 3 \
  --resume > /dev/null 2> err.txt; then fail "a tampered epoch accepted"; fi
grep -q "epoch 1 and step 4 disagree" err.txt || fail "tampered epoch message: $(cat err.txt)"
# Ctrl-C stops a command at its next progress step: exit 130, no temporary left, and the last
# checkpoint stays resumable.
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out interrupted --labels raw --epochs 100000 \
  --batch 3 > /dev/null 2> err.txt &
pid=$!
for _ in $(seq 200); do [ -f interrupted/checkpoint.json ] && break; sleep 0.1; done
kill -INT "$pid"
rc=0; wait "$pid" || rc=$?
[ "$rc" -eq 130 ] || fail "train after SIGINT exited $rc: $(cat err.txt)"
grep -q "interrupted by signal 2; partial outputs were removed" err.txt || fail "SIGINT message: $(cat err.txt)"
[ -z "$(find interrupted -name '.*')" ] || fail "SIGINT left $(find interrupted -name '.*')"
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out interrupted --labels raw --epochs 3 --batch 3 \
  --resume > out.txt 2>&1 || fail "resume after SIGINT: $(cat out.txt)"
# A NaN angle is named as a bad value, not as a missing option.
if "$dinemo" render --mesh ds/mesh.off --azimuth nan --out nan_render 2> err.txt; then fail "render --azimuth nan accepted"; fi
grep -q -- "--azimuth: 'nan' is not a finite number" err.txt || fail "NaN message: $(cat err.txt)"
# No output replaces an input of the same run, whatever name reaches it: the dataset's own
# annotations, a feature file of a record, the command's input mesh (directly or by a hard link).
cp ds/annotations.jsonl ann.bak
if "$dinemo" estimate --dataset ds --out ds/annotations.jsonl > /dev/null 2> err.txt; then fail "estimate replaced its dataset"; fi
grep -q "estimate --out: ds/annotations.jsonl is an input of this run" err.txt || fail "input message: $(cat err.txt)"
cmp -s ds/annotations.jsonl ann.bak || fail "the dataset's annotations were changed"
cp ds/features/0000.npy f0.bak
if "$dinemo" estimate --dataset ds --out ds/features/0000.npy > /dev/null 2> err.txt; then fail "estimate replaced a record's features"; fi
cmp -s ds/features/0000.npy f0.bak || fail "a record's features were changed"
"$dinemo" template --car --out t_in.off > /dev/null
ln -f t_in.off t_link.off
for target in t_in.off t_link.off ./t_in.off; do
  if "$dinemo" template --from t_in.off --out "$target" > /dev/null 2> err.txt; then fail "template replaced its input as $target"; fi
  grep -q "is an input of this run" err.txt || fail "template input message: $(cat err.txt)"
done
if "$dinemo" neural-mesh --mesh ds/mesh.off --features ds/vertex_features.npy --background ds/background_features.npy \
  --out ds/vertex_features.npy > /dev/null 2> err.txt; then fail "neural-mesh replaced its features"; fi
"$dinemo" estimate --dataset ds > /dev/null && "$dinemo" estimate --dataset ds > /dev/null || fail "estimate into its dataset twice"
# A mistyped command is named, with the nearest one.
if "$dinemo" trian --dataset cars 2> err.txt; then fail "unknown command accepted"; fi
grep -q "unknown command 'trian' (did you mean 'train'?)" err.txt || fail "unknown command message: $(cat err.txt)"
# Output that cannot be written is an error: standard output on a full device.
if [ -w /dev/full ]; then
  if "$dinemo" info model/neural_mesh.glb > /dev/full 2> err.txt; then fail "writing to /dev/full exited 0"; fi
  grep -q "cannot write standard output" err.txt || fail "/dev/full message: $(cat err.txt)"
  if "$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera 375,375,42,16 \
    > /dev/full 2> err.txt; then fail "estimate to /dev/full exited 0"; fi
fi
# A bad value is named by its flag, on one line (CLI11's own second line is gone).
for bad in "render --mesh car_cuboid.off --azimuth 0 --distance 5 --camera 99,99,9,9,20,20 --out x --near nan|--near: 'nan'" \
           "render --mesh car_cuboid.off --azimuth 0 --distance 5 --camera 99,99,9,9,20,20 --out x --threads -1|--threads: must be an integer in [0, 256], got -1" \
           "synth-cars --out x --count 1 --width -5|--width: must be an integer in [8, 8192], got -5" \
           "synth-features --out x --count 1 --dim 4|--dim: must be an integer in [9, 65536], got 4" \
           "correspond --dataset cars --mesh model/neural_mesh.glb --alpha nan|--alpha: must be a number in [0, 1], got nan" \
           "estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera=-375,375,42,16|estimate --camera: the focal lengths fx and fy must be > 0" \
           "estimate --dataset ds --camera 375,375,42,16|--camera, --mask and --channels-first are for one image" \
           "template --car --out car_cuboid.off/x.off|--out: car_cuboid.off is a file, not a folder" \
           "render --mesh car_cuboid.off --azimuth 0 --distance 5 --camera 99,99,9,9,20,20 --out car_cuboid.off/r|render --out: car_cuboid.off is a file, not a folder" \
           "estimate --bogus|The following argument was not expected: --bogus (\`dinemo estimate --help\` lists the options)"; do
  args="${bad%%|*}" expected="${bad#*|}"
  # shellcheck disable=SC2086  # the arguments are several words
  if "$dinemo" $args > /dev/null 2> err.txt; then fail "accepted: dinemo $args"; fi
  grep -qF -- "$expected" err.txt || fail "dinemo $args: expected '$expected', got: $(cat err.txt)"
  [ "$(wc -l < err.txt)" -eq 1 ] || fail "dinemo $args: more than one line: $(cat err.txt)"
done
[ ! -e x ] || fail "a refused command wrote its output"
# Two predictions for one record are refused where they are read, naming the file and lines.
head -n 1 preds.jsonl > twice.jsonl && head -n 1 preds.jsonl >> twice.jsonl
if "$dinemo" evaluate --predictions twice.jsonl --annotations ds > /dev/null 2> err.txt; then fail "duplicate predictions scored"; fi
grep -q "twice.jsonl:2: id '.*' is also the id of line 1" err.txt || fail "duplicate prediction message: $(cat err.txt)"
# Flagged estimates are scored and counted, never hidden in the score.
$py - <<'PY' || fail "flagged predictions"
import json
rows = [json.loads(l) for l in open("preds.jsonl")]
rows[0]["status"] = "no_foreground"
open("flagged.jsonl", "w").write("".join(json.dumps(r) + "\n" for r in rows))
PY
"$dinemo" evaluate --predictions flagged.jsonl --annotations ds --out flagged_eval --no-plot > flagged.txt \
  || fail "evaluate flagged: $(cat flagged.txt)"
grep -q "1 prediction(s) were flagged by estimate (no_foreground: 1) and are scored as estimated" flagged.txt \
  || fail "flagged count: $(cat flagged.txt)"
grep -q "no_foreground: 1" flagged_eval/metrics.md || fail "flagged count in metrics.md"
# render, overlay and correspond own their folders as synth-* and train do: a used one is refused,
# --force replaces it, and a folder that holds none of their files is not deleted.
render_car() { "$dinemo" render --mesh car_cuboid.off --azimuth 0.5 --elevation 0.2 --distance 5 --camera 300,300,32,32,64,64 "$@"; }
render_car --out rendered > /dev/null || fail "render"
touch rendered/stale.txt
if render_car --out rendered > /dev/null 2> err.txt; then fail "render into a used folder"; fi
grep -q "render --out: rendered is not empty" err.txt || fail "render used folder message: $(cat err.txt)"
render_car --out rendered --force > /dev/null 2> err.txt || fail "render --force"
[ -f rendered/mask.png ] && [ ! -e rendered/stale.txt ] || fail "render --force left a stale file"
[ ! -s err.txt ] || fail "a small render printed on stderr: $(cat err.txt)"
"$dinemo" render --mesh car_cuboid.off --azimuth 0.5 --distance 5 --camera 9000,9000,1024,1024,2048,2048 --out big \
  > /dev/null 2> err.txt || fail "a 2048^2 render"
grep -q "render \[#*\] 9/9" err.txt || fail "no progress bar on a large render: $(cat err.txt)"
rm -rf big
if render_car --out notours --force > /dev/null 2> err.txt; then fail "render --force deleted a foreign folder"; fi
[ -f notours/keep.txt ] || fail "render touched a foreign folder"
"$dinemo" estimate --dataset cars --mesh model/neural_mesh.glb --out cars_preds.jsonl > /dev/null
"$dinemo" overlay --dataset cars --predictions cars_preds.jsonl --mesh model/neural_mesh.glb --out overlays --limit 2 \
  > /dev/null || fail "overlay"
if "$dinemo" overlay --dataset cars --predictions cars_preds.jsonl --mesh model/neural_mesh.glb --out overlays \
  > /dev/null 2> err.txt; then fail "overlay into a used folder"; fi
grep -q "overlay --out: overlays is not empty" err.txt || fail "overlay used folder message: $(cat err.txt)"
"$dinemo" overlay --dataset cars --predictions cars_preds.jsonl --mesh model/neural_mesh.glb --out overlays --limit 1 \
  --force > /dev/null || fail "overlay --force"
[ "$(find overlays -name 'pose_*.png' | wc -l)" -eq 1 ] || fail "overlay --force kept stale pictures"
# A --force run that fails half-way (an image vanished) leaves the previous overlays as they were.
# (pose_9999.png stands for a picture that only the previous run drew.)
cp -r cars cars_gone && rm cars_gone/images/0001.png
cp overlays/pose_0000.png overlays/pose_9999.png
if "$dinemo" overlay --dataset cars_gone --predictions cars_preds.jsonl --mesh model/neural_mesh.glb --out overlays \
  --limit 3 --force > /dev/null 2> err.txt; then fail "overlay without an image"; fi
grep -q "0001.png" err.txt || fail "overlay missing-image message: $(cat err.txt)"
[ "$(find overlays -name 'pose_*.png' | wc -l)" -eq 2 ] && [ -f overlays/pose_9999.png ] \
  || fail "a failed overlay --force changed the previous overlays: $(ls overlays)"
# correspond likewise: a --force run whose images are gone keeps the previous results.
"$dinemo" correspond --dataset cars --mesh model/neural_mesh.glb --out corr --draw 1 > /dev/null || fail "correspond"
cp corr/correspondence.json corr/pair_9999.png
cp -r cars cars_noimg && rm cars_noimg/images/*.png
if "$dinemo" correspond --dataset cars_noimg --mesh model/neural_mesh.glb --out corr --force > /dev/null 2> err.txt; then
  fail "correspond without images"
fi
[ -f corr/pair_9999.png ] && [ -f corr/correspondence.md ] \
  || fail "a failed correspond --force changed the previous results: $(ls corr)"
# An existing output file is replaced, and stderr says so before the work.
"$dinemo" template --car --vertices 200 --out replaced.off > /dev/null
"$dinemo" template --car --out replaced.off > /dev/null 2> err.txt || fail "template over an existing file"
grep -q "note: replaced the existing replaced.off" err.txt || fail "replace note: $(cat err.txt)"
"$dinemo" info replaced.off | grep -q "1024" || fail "the existing file was not replaced"
# Ceres' glog warnings do not reach the user: features scaled by 1e30 make BFGS fail numerically.
"$dinemo" synth-features --out glog_ds --count 1 --level L0 > /dev/null 2>&1
$py - <<'PY' || fail "scaled features"
import numpy as np
np.save("huge.npy", (np.load("glog_ds/features/0000.npy").astype(np.float64) * 1e30).astype(np.float32))
PY
"$dinemo" estimate --mesh glog_ds/neural_mesh.glb --features huge.npy --camera 375,375,42,16 --no-mask --vs-minimizer lm \
  --polish 1000 > /dev/null 2> err.txt || fail "estimate on scaled features: $(cat err.txt)"
if grep -q "InitGoogleLogging\|line_search\|^[WEF][0-9]" err.txt; then fail "glog lines on stderr: $(cat err.txt)"; fi
# The dense cost with an empty mask: flagged, not a Ceres abort.
$py -c "import numpy as np, zlib, struct
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
raw = b''.join(b'\0' + bytes(84) for _ in range(32))
open('black.png', 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 84, 32, 8, 0, 0, 0, 0)) + chunk(b'IDAT', zlib.compress(raw)) + chunk(b'IEND', b''))"
"$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy --camera 375,375,42,16 --mask black.png \
  --cost dense > dense.jsonl 2> err.txt || fail "dense cost, empty mask: $(cat err.txt)"
grep -q '"status":"no_foreground"' dense.jsonl || fail "dense cost, empty mask, status: $(cat dense.jsonl)"
grep -q '"std_deg":\[null,null,null\]' dense.jsonl || fail "a flagged estimate reports a spread: $(cat dense.jsonl)"
# --version names the dot kernel; DINEMO_DOT_KERNEL picks it, and a wrong name is an error.
version=$(DINEMO_DOT_KERNEL=eigen "$dinemo" --version) || fail "--version with DINEMO_DOT_KERNEL=eigen failed"
[[ "$version" == *"(feature dots: eigen)"* ]] || fail "--version with DINEMO_DOT_KERNEL=eigen: $version"
if DINEMO_DOT_KERNEL=sse9 "$dinemo" estimate --mesh ds/neural_mesh.glb --features ds/features/0000.npy \
  --camera 375,375,42,16 > /dev/null 2> err.txt; then fail "DINEMO_DOT_KERNEL=sse9 accepted"; fi
grep -q "DINEMO_DOT_KERNEL=sse9: not a kernel" err.txt || fail "DINEMO_DOT_KERNEL=sse9 message: $(cat err.txt)"
# A subnormal number is finite; --help and --version check standard output too.
render_car --theta 1e-320 --out subnormal > /dev/null 2> err.txt || fail "a subnormal theta refused: $(cat err.txt)"
if [ -w /dev/full ]; then
  if "$dinemo" estimate --help > /dev/full 2> err.txt; then fail "--help to /dev/full exited 0"; fi
  grep -q "cannot write standard output" err.txt || fail "--help to /dev/full message: $(cat err.txt)"
fi
# A folder where no file can be created is refused before the work (access() says yes to root).
if [ -d /proc/self ]; then
  if "$dinemo" estimate --dataset ds --out /proc/x.jsonl > /dev/null 2> err.txt; then fail "--out /proc/x.jsonl accepted"; fi
  grep -q -- "--out: .*/proc" err.txt || fail "--out under /proc message: $(cat err.txt)"
  if grep -q "estimate \[" err.txt; then fail "--out under /proc checked after the work"; fi
fi
# Ctrl-C stops synth-* at once. Its output is staged beside --out: an interrupted --force run
# leaves the previous dataset as it was, and no staging folder.
"$dinemo" synth-features --out synth_interrupted --count 1 --level L0 > /dev/null 2>&1
cp synth_interrupted/annotations.jsonl before.jsonl
$py - "$dinemo" <<'PY' || fail "synth-features --force interrupted"
import os, signal, subprocess, sys, time
p = subprocess.Popen([sys.argv[1], "synth-features", "--out", "synth_interrupted", "--force", "--count", "3000",
                      "--level", "L0"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
time.sleep(1.5)
p.send_signal(signal.SIGINT)
_, err = p.communicate(timeout=20)
assert p.returncode == 130, (p.returncode, err)
left = [f for f in os.listdir(".") if f.startswith(".synth_interrupted.")]
assert not left, left
PY
cmp -s before.jsonl synth_interrupted/annotations.jsonl || fail "an interrupted --force run changed the dataset"
[ "$(ls synth_interrupted/features | wc -l)" -eq 1 ] || fail "an interrupted --force run mixed datasets"
# One training step: gnuplot's "empty x range" warning does not reach stderr.
"$dinemo" train --dataset cars --reference cars/reference_car.glb --out one_step --labels raw --epochs 1 --batch 3 \
  --limit 3 > /dev/null 2> err.txt || fail "a one-step train: $(cat err.txt)"
if grep -q "empty x range\|Warning" err.txt; then fail "gnuplot warned on one step: $(cat err.txt)"; fi
[ -s one_step/loss.png ] || fail "no loss curve for one step"
echo "cli_end_to_end: all checks passed"
