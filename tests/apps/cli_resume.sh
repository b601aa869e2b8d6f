#!/usr/bin/env bash
# cli_resume.sh DINEMO WORKDIR: a train run stopped by SIGINT and by SIGKILL at random points and
# resumed with --resume until done ends with the files of the run that was never stopped, byte
# for byte; a run with another seed does not, so the comparison can fail.
set -euo pipefail
dinemo="$1"; work="$2"
rm -rf "$work"; mkdir -p "$work"; cd "$work"
fail() { echo "FAIL: $*" >&2; exit 1; }
py=/usr/bin/python3
# The kill points are random; DINEMO_RESUME_SEED=N replays those of a failed run.
seed="${DINEMO_RESUME_SEED:-$RANDOM}"
RANDOM=$seed
echo "cli_resume: kill points drawn with DINEMO_RESUME_SEED=$seed"

# Six images in batches of 3 on a 136-vertex cuboid: an epoch is 2 steps and its checkpoint.
"$dinemo" synth-cars --out cars --count 6 --seed 3 --level L0 > /dev/null
"$dinemo" template --car --vertices 100 --out small.off > /dev/null
epochs=24
settings=(--dataset cars --reference cars/reference_car.glb --template small.off --labels raw --batch 3 --views 4)
train() { "$dinemo" train "${settings[@]}" --epochs $epochs "$@"; }
# Epochs done by the checkpoint in folder $1 (0 when there is none yet): the first field written.
epoch_of() {
  local e
  e=$(head -c 24 "$1/checkpoint.json" 2> /dev/null | grep -o '"epoch":[0-9]*' | cut -d: -f2 || true)
  echo "${e:-0}"
}

train --out straight --seed 5 > /dev/null 2> err.txt || fail "uninterrupted run: $(cat err.txt)"

# stop SIGNAL AFTER: resumes the run in 'resumed', waits until its checkpoint holds AFTER epochs,
# times the next epoch, and sends SIGNAL at a uniformly random point of the one after it (the
# writes of its checkpoint included). The watcher polls every millisecond, which a shell loop
# cannot on a loaded machine.
stop() {
  $py - "$1" "$2" "$RANDOM" "$dinemo" train "${settings[@]}" --epochs $epochs --out resumed --seed 5 --resume <<'PY' \
    || fail "SIG$1 after epoch $2"
import json, random, re, signal, subprocess, sys, time
name, after, seed, cmd = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
random.seed(seed)
def epoch():
    try:
        with open("resumed/checkpoint.json", "rb") as f:
            m = re.search(rb'"epoch":([0-9]+)', f.read(24))
        return int(m.group(1)) if m else 0
    except OSError:
        return 0
with open("out.txt", "wb") as out, open("err.txt", "wb") as err:
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=err)
    while p.poll() is None and epoch() < after:
        time.sleep(0.001)
    t = time.monotonic()
    while p.poll() is None and epoch() < after + 1:
        time.sleep(0.001)
    time.sleep(random.uniform(0, time.monotonic() - t))
    before = epoch()
    if p.poll() is None:
        p.send_signal(getattr(signal, "SIG" + name))
    rc = p.wait()
# 0: the run ended before the signal came.
ok = {"INT": (130, 0), "KILL": (-9, 0)}[name]
if rc not in ok:
    sys.exit(f"train stopped by SIG{name} exited {rc}: " + open("err.txt").read())
# What the killed run left is a complete checkpoint, no older than the one seen before the kill.
json.load(open("resumed/checkpoint.json"))
if epoch() < before:
    sys.exit(f"SIG{name} took the checkpoint back from epoch {before} to {epoch()}")
print(f"cli_resume: SIG{name} during epoch {before + 1} (exit {rc})")
PY
}

stop INT $((1 + RANDOM % 6))
grep -q "interrupted by signal 2" err.txt || [ "$(epoch_of resumed)" -eq "$epochs" ] || fail "SIGINT: $(cat err.txt)"
stop KILL $(($(epoch_of resumed) + 1 + RANDOM % 5))
stop KILL $(($(epoch_of resumed) + 1 + RANDOM % 5))
train --out resumed --seed 5 --resume > out.txt 2> err.txt || fail "the last resume: $(cat err.txt)"
[ "$(epoch_of resumed)" -eq "$epochs" ] || fail "the resumed run ended at epoch $(epoch_of resumed)"
# The killed writers' temporaries are gone: the resumed run removes them.
left=$(find resumed -name '.*.tmp-*' | head -n 3)
[ -z "$left" ] || fail "temporaries left after the resume: $left"
for f in neural_mesh.glb checkpoint.glb checkpoint.json loss.csv train.json; do
  cmp -s straight/$f resumed/$f || fail "resumed/$f differs from the uninterrupted run's"
done

# The comparison sees a different model: another seed.
train --out other --seed 6 > /dev/null 2> err.txt || fail "run with seed 6: $(cat err.txt)"
if cmp -s straight/neural_mesh.glb other/neural_mesh.glb; then fail "seeds 5 and 6 gave the same model"; fi

# A state changed after it was written no longer matches its digest: refused, not resumed from.
rm -rf broken && cp -r straight broken
$py -c "import json, sys; d = json.load(open(sys.argv[1])); t = d['state']['vertex_bank']; t['float32'] = 'AAAA' + t['float32'][4:]; json.dump(d, open(sys.argv[1], 'w'))" \
  broken/checkpoint.json
if train --seed 5 --out broken --resume > /dev/null 2> err.txt; then fail "resumed from a changed state"; fi
grep -q "checkpoint.json: 'state' does not match its digest 'state_sha256'" err.txt || fail "digest message: $(cat err.txt)"
# A checkpoint whose optimiser state was cut or removed (and its digest made to match) is refused
# by field.
tamper() {  # PYTHON-STATEMENT-ON-d EXPECTED-MESSAGE-REGEX
  rm -rf broken && cp -r straight broken
  $py -c "import json, sys, hashlib; d = json.load(open(sys.argv[1])); $1
d['state_sha256'] = hashlib.sha256(json.dumps(d['state'], separators=(',', ':'), sort_keys=True).encode()).hexdigest()
json.dump(d, open(sys.argv[1], 'w'))" broken/checkpoint.json
  if train --seed 5 --out broken --resume > /dev/null 2> err.txt; then fail "resumed after: $1"; fi
  grep -qE "$2" err.txt || fail "message after '$1': $(cat err.txt)"
}
tamper "t = d['state']['adam.vertex_bank.m']; t['float32'] = t['float32'][:-8]" \
  "checkpoint.json: field 'state.adam.vertex_bank.m' is 136x128 \\([0-9]+ bytes of float32\\) but holds [0-9]+ bytes"
tamper "d['state']['adam.background_bank.v']['shape'] = [31, 128]" \
  "checkpoint.json: field 'state.adam.background_bank.v' is 31x128 .* but holds"
tamper "d['state']['adam.background_bank.v']['shape'] = [64, 64]" \
  "checkpoint.json: 'adam.background_bank.v' is 64x64, expected 32x128"
tamper "del d['state']['adam.vertex_bank.m']" \
  "checkpoint.json: the Adam state of 'vertex_bank' needs 'adam.vertex_bank.m'"
tamper "[d['state'].pop(k) for k in list(d['state']) if k.startswith('adam.')]" \
  "checkpoint.json: 'state.adam.vertex_bank.step' is missing, expected the $((2 * epochs)) steps done"
echo "cli_resume: all checks passed"
