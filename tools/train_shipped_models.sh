#!/usr/bin/env bash
# Reproduces the shipped model sets assets/models/{m1,m2,m3}: collects the full synthetic
# dataset (the paper's protocol, seed 1: 4000 frames per training object, 750 per test object)
# and trains M3, M2 and M1 on the training objects only; M2 and M1 take M3's classifier, its
# classes merged into theirs (one classifier trained instead of three). The settings come
# from the accuracy-vs-cost table in results/model-cost.md and results/table2.md: the surface
# regressors read a 32×32 frame with the paper's widths (32, 32, 64, 64, 64) and train up to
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
# 2026-12-17, retrained to its shipped bytes with the new code that day). Since the thread
# count does not change a bit either, the sets train in two lanes side by side, each on half
# the cores (one thread each on 2 cores does more work a second than one training on both):
# first M3's classifier alone (--classifier-only, on every core), then M3's regressors in one
# lane beside M2 and then M1 in the other, both taking that classifier. It writes into
# assets/models as it goes (M3's card lists the classifier alone until M3's lane ends): an
# interrupted run leaves partial sets there, `git checkout assets/models` restores them.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
mkdir -p out/train-shipped
target/release/tacpalm collect --out data/synthetic
start=$SECONDS
# Every network's settings; the set, its extra flags and the output go after them.
common=(--data data/synthetic --input 32 --edge-input 64 --classifier-input 64
  --channels 32,32,64,64,64 --edge-channels 16,16,32,32,32 --classifier-channels 16,16,32,32,32
  --classifier-epochs 4 --patience 5
  --learning-rate 1e-3 --lr-decay 0.5 --lr-patience 2 --batch 32 --seed 1 --mirror-augment
  --sign-margin 15 --edge-sign-margin 0 --out assets/models)
# M3's regressors: one network for its five surface classes, one for its two edge classes,
# each class a head (--shared-trunk: results/table2.md), trained longer. M2 and M1 keep the
# paper's one network per class, 20 epochs for the surfaces and 24 for the edge, and take
# M3's classifier (7 classes), its classes merged into theirs; M1's edge regressor is M2's
# (the same class, data and options: it would train to the same bytes).
m3=(--model-set m3 --shared-trunk --epochs 30 --edge-epochs 48 --magnitude-encoding sin-cos)
coarse=(--classifier-from assets/models/m3 --epochs 20 --edge-epochs 24)
# train LOG ARGS…: one training, its log (and wall time, last line) in out/train-shipped/LOG.log.
train() {
  local log=$1
  shift
  if ! /usr/bin/env time -f "$log: %e s wall" target/release/tacpalm -v train "${common[@]}" "$@" \
    2> "out/train-shipped/$log.log"; then
    echo "training $log failed; its log: out/train-shipped/$log.log" >&2
    return 1
  fi
}
train m3-classifier "${m3[@]}" --classifier-only
lane_threads=$(($(nproc) / 2))
if [ "$lane_threads" -lt 1 ]; then lane_threads=1; fi
export RAYON_NUM_THREADS=$lane_threads
# Each lane in its own process group (job control), so that an interrupted run stops both
# lanes' trainings too instead of leaving them running in the background.
set -m
lanes=()
trap 'kill -TERM -- "${lanes[@]/#/-}" 2> /dev/null; exit 130' INT TERM
train m3 "${m3[@]}" --classifier-from assets/models/m3 &
lanes+=("$!")
(
  train m2 --model-set m2 "${coarse[@]}"
  train m1 --model-set m1 "${coarse[@]}" --regressors-from assets/models/m2
) &
lanes+=("$!")
failed=0
for lane in "${lanes[@]}"; do wait "$lane" || failed=1; done
unset RAYON_NUM_THREADS
for log in m3-classifier m3 m2 m1; do tail -n 1 "out/train-shipped/$log.log" 2> /dev/null || true; done
echo "all sets: $((SECONDS - start)) s wall"
if [ "$failed" -ne 0 ]; then exit 1; fi
target/release/tacpalm eval --models assets/models/m1 --models assets/models/m2 \
  --models assets/models/m3 --data data/synthetic --out results/table2
