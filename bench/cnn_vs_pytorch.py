#!/usr/bin/env python3
"""The paper's tactile CNN in PyTorch (CPU) next to `tacpalm bench cnn`, in the same run.

Same network as plugins/perception/src/net.rs: five blocks of conv 3x3 (padding 1) -> batch
norm -> ELU -> 2x2 max-pool, dense 64 -> ELU -> linear 3; binary frames in [0, 1]; training
steps of forward + MSE + backward + Adam (lr 1e-4) on a batch; single-frame inference in eval
mode under no_grad. Both sides use the same number of threads (default 2).

    pip install torch numpy
    python3 bench/cnn_vs_pytorch.py --input 64 --input 128 [--threads 2] [--json out.json]

The tacpalm side runs `target/release/tacpalm bench cnn` (built with `cargo build --release`
if missing). Prints one table with the ratios tacpalm / PyTorch (training images/s: higher is
better; latency: PyTorch / tacpalm, higher is better).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def torch_bench(px, channels, batch, steps, frames, threads):
    import torch
    from torch import nn

    torch.set_num_threads(threads)
    torch.manual_seed(1)
    layers, c_in = [], 1
    for c in channels:
        layers += [nn.Conv2d(c_in, c, 3, padding=1), nn.BatchNorm2d(c), nn.ELU(), nn.MaxPool2d(2)]
        c_in = c
    side = px // 32
    net = nn.Sequential(*layers, nn.Flatten(), nn.Linear(c_in * side * side, 64), nn.ELU(),
                        nn.Linear(64, 3))
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    x = (torch.rand(batch, 1, px, px) > 0.5).float()
    y = torch.rand(batch, 3) * 2 - 1

    def step():
        opt.zero_grad()
        loss = nn.functional.mse_loss(net(x), y)
        loss.backward()
        opt.step()

    net.train()
    for _ in range(2):
        step()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    train_ips = steps * batch / (time.perf_counter() - t)

    net.eval()
    frame = x[:1]
    times = []
    with torch.no_grad():
        for i in range(frames + 5):
            t = time.perf_counter()
            net(frame).numpy()
            if i >= 5:
                times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return {
        "implementation": f"PyTorch {torch.__version__}",
        "input_px": px,
        "channels": channels,
        "batch": batch,
        "threads": threads,
        "train_images_per_s": train_ips,
        "infer_ms_median": statistics.median(times),
        "infer_ms_p90": times[round((len(times) - 1) * 0.9)],
    }


def tacpalm_bench(binary, px, channels, batch, steps, frames, threads):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cnn.json")
        env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
        subprocess.run([binary, "bench", "cnn", "--input", str(px), "--channels",
                        ",".join(map(str, channels)), "--batch", str(batch), "--steps",
                        str(steps), "--frames", str(frames), "--json", out],
                       check=True, env=env, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--input", type=int, action="append", help="input side, px (repeatable)")
    ap.add_argument("--channels", default="32,32,64,64,64")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--binary", default="target/release/tacpalm")
    ap.add_argument("--json", help="write all rows here")
    a = ap.parse_args()
    channels = [int(c) for c in a.channels.split(",")]
    if not os.path.exists(a.binary):
        subprocess.run(["cargo", "build", "--release"], check=True)
    rows = []
    for px in a.input or [64, 128]:
        steps = a.steps if px <= 64 else max(5, a.steps // 4)
        ours = tacpalm_bench(a.binary, px, channels, a.batch, steps, a.frames, a.threads)
        theirs = torch_bench(px, channels, a.batch, steps, a.frames, a.threads)
        rows.append({"tacpalm": ours, "pytorch": theirs})
        print(f"{px}x{px}: training {ours['train_images_per_s']:.1f} vs "
              f"{theirs['train_images_per_s']:.1f} images/s "
              f"(x{ours['train_images_per_s'] / theirs['train_images_per_s']:.2f}); "
              f"inference {ours['infer_ms_median']:.2f} vs {theirs['infer_ms_median']:.2f} ms "
              f"(x{theirs['infer_ms_median'] / ours['infer_ms_median']:.2f})", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
