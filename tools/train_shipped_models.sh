#!/usr/bin/env bash
# Reproduces the shipped model sets assets/models/{m1,m2,m3}: collects the full synthetic
# dataset (the paper's protocol, seed 1: 4000 frames per training object, 750 per test object;
# on eight sensors in turn, the nominal one and those drawn from seeds 4 to 10, so that the
# models do not learn one sensor's quirks: results/sensors.md) and trains M3, M2 and M1 on
# the training objects only; M2 and M1 take M3's classifier, its classes merged into theirs
# (one classifier trained instead of three). The settings come from the accuracy-vs-cost
# table in results/model-cost.md and results/table2.md: the surface regressors read a 32×32
# frame with the paper's widths (32, 32, 64, 64, 64) and train up to
# 20 epochs, the edge regressors and the classifier read 64×64 (a curved edge needs the finer
# frame) with half those widths and their own epoch limits; every network sees its
# mini-batches through the palm's mirrors (--mirror-augment, results/table2.md); M3's signed
# surface regressors also learn from the other yaw sign's frames within 15° of their range's
# ends (--sign-margin; the edges' show no edge effect: --edge-sign-margin 0), and share one
# network per kind (--shared-trunk) trained longer: 30 epochs for the surfaces, 48 for the
# edges (their validation loss still falling at 20 and 24, and the edges' at 36), their
# |yaw| learned as (sin, cos) of its phase (--magnitude-encoding sin-cos: lower yaw errors on
# every yawed object, results/table2.md). Logs go to out/train-shipped/. Since 2026-12-21 the
# weights come out in the same bits on every x86-64 host with FMA and any thread count
# (tacpalm_conv: host-independent GEMM blocks, thread-independent sums): those a host with
# a 32 KiB 8-way L1 gave before (M3 was retrained so that day; M2's edge regressor, trained
# 2026-12-17, retrained to its shipped bytes with the new code that day).
#
# Since neither the thread count nor the other networks change a network's bits, every
# network trains as its own job (`train --networks`, a part in out/train-shipped/parts/), one
# thread each, as many side by side as there are cores (one thread each on 2 cores does more
# work a second than one training on both), longest first, the next starting as one ends;
# then `train --assemble` writes each set into assets/models from its parts, training nothing
# (M1's edge regressor is M2's: the same class, data and options). assets/models is not
# touched until every part is trained; Ctrl-C or TERM stops every job.
set -euo pipefail
self="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
cd "$(dirname "$0")/.."
parts=out/train-shipped/parts
# Every network's settings; the set, its extra flags and the output go after them.
common=(--data data/synthetic --input 32 --edge-input 64 --classifier-input 64
  --channels 32,32,64,64,64 --edge-channels 16,16,32,32,32 --classifier-channels 16,16,32,32,32
  --classifier-epochs 4 --patience 5
  --learning-rate 1e-3 --lr-decay 0.5 --lr-patience 2 --batch 32 --seed 1 --mirror-augment
  --sign-margin 15 --edge-sign-margin 0)
# M3's regressors: one network for its five surface classes, one for its two edge classes,
# each class a head (--shared-trunk: results/table2.md), trained longer. M2 and M1 keep the
# paper's one network per class, 20 epochs for the surfaces and 24 for the edge.
m3=(--model-set m3 --shared-trunk --epochs 30 --edge-epochs 48 --magnitude-encoding sin-cos)
m2=(--model-set m2 --epochs 20 --edge-epochs 24)
m1=(--model-set m1 --epochs 20 --edge-epochs 24)
# part NAME ARGS…: one job, some networks of a set trained into $parts/NAME/; its log (and
# wall time, last line) in out/train-shipped/NAME.log.
part() {
  local name=$1
  shift
  if ! /usr/bin/env time -f "$name: %e s wall" target/release/tacpalm -v train "${common[@]}" \
    --out "$parts/$name" "$@" 2> "out/train-shipped/$name.log"; then
    echo "training $name failed; its log: out/train-shipped/$name.log" >&2
    return 1
  fi
}
if [ "${1-}" = --part ]; then
  shift
  part "$@"
  exit
fi
cargo build --release
mkdir -p "$parts"
target/release/tacpalm collect --sensors nominal,4,5,6,7,8,9,10 --out data/synthetic
start=$SECONDS
# The jobs, in the order they start (one thread each, wall: 2026-12-23 / 2026-12-21 on the
# Zen 3 host — M3's edges 1 875 / 1 500 s, surfaces 1 242 / 975, M1's curved 826 / 691, M2's
# edge 978 / 714, the classifier 397 / 356, M2's cylinder 340 / 210, ellipsoid 272 / 223,
# sphere 263 / 219): longest first, but M1's curved before M2's edge and the small ones in
# this order, which on two cores splits both days' times most evenly (3 116 / 2 451 s in
# all, against 3 229 / 2 478 s strictly longest first). With the kernels of 2026-12-24 (the
# same bits) that day: 1 131, 799, 558, 584, 288, 193, 206, 235 s — 2 074 s in all; on the
# eight-sensor data of 2026-12-25 (EPYC host): 1 286, 1 078, 552, 495, 238, 170, 167, 177 s —
# 2 128 s in all.
cat > "$parts/jobs.txt" << EOF
m3-edges ${m3[*]} --networks edges
m3-surfaces ${m3[*]} --networks surfaces
m1-curved ${m1[*]} --networks curved
m2-edge ${m2[*]} --networks edge
m3-classifier ${m3[*]} --networks classifier
m2-cylinder ${m2[*]} --networks cylinder
m2-ellipsoid ${m2[*]} --networks ellipsoid
m2-sphere ${m2[*]} --networks sphere
EOF
export RAYON_NUM_THREADS=1
# The jobs in a process group of their own (job control), so that an interrupted run stops
# them too instead of leaving them running in the background.
set -m
xargs -P "$(nproc)" -L 1 -a "$parts/jobs.txt" bash "$self" --part &
queue=$!
trap 'kill -TERM -- "-$queue" 2> /dev/null; exit 130' INT TERM
failed=0
wait "$queue" || failed=1
unset RAYON_NUM_THREADS
while read -r name _; do
  tail -n 1 "out/train-shipped/$name.log" 2> /dev/null || true
done < "$parts/jobs.txt"
echo "all parts: $((SECONDS - start)) s wall"
if [ "$failed" -ne 0 ]; then exit 1; fi
classifier=(--classifier-from "$parts/m3-classifier/m3")
take() { for name in "$@"; do echo --regressors-from "$parts/$name/${name%%-*}"; done; }
# shellcheck disable=SC2046 # take's words are flags and paths without blanks
{
  target/release/tacpalm train --assemble "${common[@]}" --out assets/models "${m3[@]}" \
    "${classifier[@]}" $(take m3-surfaces m3-edges)
  target/release/tacpalm train --assemble "${common[@]}" --out assets/models "${m2[@]}" \
    "${classifier[@]}" $(take m2-sphere m2-ellipsoid m2-cylinder m2-edge)
  target/release/tacpalm train --assemble "${common[@]}" --out assets/models "${m1[@]}" \
    "${classifier[@]}" $(take m1-curved m2-edge)
}
echo "all sets: $((SECONDS - start)) s wall"
# Table 2 is sensor A's, the nominal sensor every other result page runs on: its own test
# frames (the same poses as data/synthetic's test split, all on the nominal sensor).
target/release/tacpalm collect --train-per-object 0 --out data/sensor-a
target/release/tacpalm eval --models assets/models/m1 --models assets/models/m2 \
  --models assets/models/m3 --data data/sensor-a --out results/table2
