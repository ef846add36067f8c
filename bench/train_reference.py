#!/usr/bin/env python3
"""A PyTorch reference for `tacpalm train`'s pose regressor, on a dataset in a published
Bristol TacTip layout.

The network is the lab's: five blocks of 3x3 convolution (valid padding; `--padding same`
for TacPalm's) -> batch norm -> ELU (`--activation relu`) -> 2x2 max-pool, widths
32, 32, 64, 64, 64; dense 64 -> activation -> linear. Adam at 1e-3, halved after 2 epochs
without a better validation loss; batch 32; MSE on targets scaled to [-1, 1] by the
training split's range, a rotation target whose training range spans 180 degrees or more as
(sin, cos) and scored modulo 360. 20 % of the training split (seeded) is held out as the
validation set; the weights of the best validation epoch are kept. After every epoch the
published held-out split's mean absolute error of each target is printed in physical
units (mm, degrees).

Layouts read (the same as `tacpalm train`): `DIR/targets.csv`; `train/` + `val/` or `test/`;
`csv_train/` + `csv_val/`; images in each split's `images/`, the folder its `meta.json`
names (`image_dir`, by its last component where the path does not exist), or `frames_bw/`
/ `images/` beside the splits. Image column `sensor_image` or `image_name`; pose columns
`pose_1`..`pose_6` or `pose_x`..`pose_Rz`. Frames are resized to `--input` with an area
filter when not that size, values /255.

    pip install torch numpy pillow
    python3 bench/train_reference.py --data DIR --targets pose_2,pose_3,pose_6 \
        --epochs 14 --input 128 --threads 2 [--json out.json]
"""

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np
from PIL import Image

AXES = ["x", "y", "z", "Rx", "Ry", "Rz"]
ROTATIONS = {"Rx", "Ry", "Rz"}


def axis_of(name):
    """`pose_2`, `pose_y`, `y` -> `y`."""
    n = name.strip()
    if n.startswith("pose_"):
        n = n[5:]
    if n.isdigit() and 1 <= int(n) <= 6:
        return AXES[int(n) - 1]
    for a in AXES:
        if n.lower() == a.lower():
            return a
    sys.exit(f"unknown target {name!r}: use pose_1..pose_6, pose_x..pose_Rz or x..Rz")


def splits_of(data):
    if os.path.isfile(os.path.join(data, "targets.csv")):
        return data, None
    for train, held in [("train", ["val", "test"]), ("csv_train", ["csv_val"])]:
        t = os.path.join(data, train)
        if os.path.isfile(os.path.join(t, "targets.csv")):
            for h in held:
                hp = os.path.join(data, h)
                if os.path.isfile(os.path.join(hp, "targets.csv")):
                    return t, hp
            return t, None
    sys.exit(f"{data}: no targets.csv, train/, or csv_train/")


def image_folder(data, split):
    own = os.path.join(split, "images")
    if os.path.isdir(own):
        return own
    meta = os.path.join(split, "meta.json")
    if os.path.isfile(meta):
        with open(meta) as f:
            d = json.load(f).get("image_dir")
        if d:
            for c in [d, os.path.join(split, d), os.path.join(data, d),
                      os.path.join(data, os.path.basename(d.rstrip("/"))),
                      os.path.join(split, os.path.basename(d.rstrip("/")))]:
                if os.path.isdir(c):
                    return c
    for c in ["frames_bw", "images"]:
        if os.path.isdir(os.path.join(data, c)):
            return os.path.join(data, c)
    return own


def read_split(data, split, axes, px):
    folder = image_folder(data, split)
    with open(os.path.join(split, "targets.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{split}: no rows")
    cols = rows[0].keys()
    image_col = "sensor_image" if "sensor_image" in cols else "image_name"
    col = {}
    for a in axes:
        i = AXES.index(a) + 1
        for c in [f"pose_{i}", f"pose_{a}"]:
            if c in cols:
                col[a] = c
                break
        else:
            sys.exit(f"{split}/targets.csv has no column for {a}")
    xs = np.zeros((len(rows), 1, px, px), np.float32)
    ys = np.zeros((len(rows), len(axes)), np.float64)
    for k, r in enumerate(rows):
        im = Image.open(os.path.join(folder, r[image_col])).convert("L")
        if im.size != (px, px):
            im = im.resize((px, px), Image.BOX)
        xs[k, 0] = np.asarray(im, np.float32) / 255.0
        ys[k] = [float(r[col[a]]) for a in axes]
    return xs, ys


class Encoding:
    """Targets scaled to [-1, 1] by the training range; a rotation spanning >= 180 degrees
    as (sin, cos)."""

    def __init__(self, axes, y):
        self.parts = []
        for j, a in enumerate(axes):
            lo, hi = float(y[:, j].min()), float(y[:, j].max())
            circular = a in ROTATIONS and hi - lo >= 180.0
            self.parts.append((a, circular, lo, hi))

    def width(self):
        return sum(2 if c else 1 for _, c, _, _ in self.parts)

    def encode(self, y):
        out = []
        for j, (_, circ, lo, hi) in enumerate(self.parts):
            if circ:
                r = np.radians(y[:, j])
                out += [np.sin(r), np.cos(r)]
            else:
                out.append(2 * (y[:, j] - lo) / max(hi - lo, 1e-12) - 1)
        return np.stack(out, 1).astype(np.float32)

    def decode(self, o):
        out, i = [], 0
        for _, circ, lo, hi in self.parts:
            if circ:
                out.append(np.degrees(np.arctan2(o[:, i], o[:, i + 1])))
                i += 2
            else:
                out.append((o[:, i] + 1) / 2 * (hi - lo) + lo)
                i += 1
        return np.stack(out, 1)

    def mae(self, pred, true):
        res = {}
        for j, (a, circ, _, _) in enumerate(self.parts):
            d = pred[:, j] - true[:, j]
            if circ:
                d = (d + 180.0) % 360.0 - 180.0
            res[a] = float(np.mean(np.abs(d)))
        return res


def build(px, outputs, padding, activation, channels=(32, 32, 64, 64, 64), dense=64):
    import torch
    from torch import nn

    act = {"elu": nn.ELU, "relu": nn.ReLU}[activation]
    layers, c_in, side = [], 1, px
    pad = 1 if padding == "same" else 0
    for c in channels:
        layers += [nn.Conv2d(c_in, c, 3, padding=pad), nn.BatchNorm2d(c), act(), nn.MaxPool2d(2)]
        c_in = c
        side = (side + 2 * pad - 2) // 2
    return nn.Sequential(*layers, nn.Flatten(), nn.Linear(c_in * side * side, dense), act(),
                         nn.Linear(dense, outputs))


def he_normal_(net, seed):
    """TacPalm's own initialisation (plugins/perception/src/net.rs `seed_weights`):
    He-normal weights, biases uniform in +-0.01, unit batch-norm scales."""
    import torch
    g = torch.Generator().manual_seed(seed)
    for m in net.modules():
        if isinstance(m, (torch.nn.Conv2d, torch.nn.Linear)):
            fan_in = m.weight[0].numel()
            with torch.no_grad():
                m.weight.normal_(0, math.sqrt(2.0 / fan_in), generator=g)
                m.bias.uniform_(-0.01, 0.01, generator=g)


def predict(net, x, torch):
    net.eval()
    outs = []
    with torch.no_grad():
        for s in range(0, len(x), 256):
            outs.append(net(torch.from_numpy(x[s:s + 256])).numpy())
    return np.concatenate(outs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--train-split", help="training split folder under --data (default: auto)")
    ap.add_argument("--test-split", help="held-out split folder under --data (default: auto)")
    ap.add_argument("--targets", default="pose_2,pose_3,pose_6")
    ap.add_argument("--epochs", type=int, default=14)
    ap.add_argument("--input", type=int, default=128)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--learning-rate", type=float, default=1e-3)
    ap.add_argument("--lr-decay", type=float, default=0.5)
    ap.add_argument("--lr-patience", type=int, default=2)
    ap.add_argument("--val-fraction", type=float, default=0.2)
    ap.add_argument("--padding", choices=["valid", "same"], default="valid")
    ap.add_argument("--activation", choices=["elu", "relu"], default="elu")
    ap.add_argument("--init", choices=["torch", "he-normal"], default="torch",
                    help="PyTorch's default (Kaiming-uniform, a=sqrt(5)) or TacPalm's")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", help="write the per-epoch numbers here")
    a = ap.parse_args()

    import torch
    from torch import nn

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    axes = [axis_of(t) for t in a.targets.split(",")]
    if a.train_split:
        train_dir = os.path.join(a.data, a.train_split)
        test_dir = os.path.join(a.data, a.test_split) if a.test_split else None
    else:
        train_dir, test_dir = splits_of(a.data)
    t0 = time.perf_counter()
    x, y = read_split(a.data, train_dir, axes, a.input)
    xt, yt = read_split(a.data, test_dir, axes, a.input) if test_dir else (None, None)
    load_s = time.perf_counter() - t0
    enc = Encoding(axes, y)
    rng = np.random.default_rng(a.seed)
    order = rng.permutation(len(x))
    n_val = min(max(round(len(x) * a.val_fraction), 1), len(x) - 1)
    val, tr = order[:n_val], order[n_val:]
    ye = enc.encode(y)
    xv, yv = torch.from_numpy(x[val]), torch.from_numpy(ye[val])
    net = build(a.input, enc.width(), a.padding, a.activation)
    if a.init == "he-normal":
        he_normal_(net, a.seed)
    opt = torch.optim.Adam(net.parameters(), lr=a.learning_rate)
    lr, best, best_state, stalled = a.learning_rate, math.inf, None, 0
    history = []
    print(f"{len(tr)} training, {len(val)} validation, "
          f"{0 if xt is None else len(xt)} held-out frames at {a.input}x{a.input} "
          f"(loaded in {load_s:.1f} s); targets {axes} as {enc.width()} outputs "
          f"({[('sin,cos' if c else f'[{lo:g},{hi:g}]') for _, c, lo, hi in enc.parts]})",
          flush=True)
    train_s = 0.0
    for epoch in range(1, a.epochs + 1):
        t = time.perf_counter()
        net.train()
        perm = rng.permutation(tr)
        total, count = 0.0, 0
        for s in range(0, len(perm), a.batch):
            b = perm[s:s + a.batch]
            if len(b) < 2:
                continue
            opt.zero_grad()
            loss = nn.functional.mse_loss(net(torch.from_numpy(x[b])), torch.from_numpy(ye[b]))
            loss.backward()
            opt.step()
            total += loss.item()
            count += 1
        val_loss = float(nn.functional.mse_loss(torch.from_numpy(predict(net, xv.numpy(), torch)), yv))
        train_s += time.perf_counter() - t
        row = {"epoch": epoch, "train_loss": total / max(count, 1), "val_loss": val_loss,
               "lr": lr, "seconds": time.perf_counter() - t}
        if val_loss < best:
            best, stalled = val_loss, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            stalled += 1
            if stalled >= a.lr_patience and a.lr_decay < 1:
                lr *= a.lr_decay
                stalled = 0
                for g in opt.param_groups:
                    g["lr"] = lr
        if xt is not None:
            row["held_out_mae"] = enc.mae(enc.decode(predict(net, xt, torch)), yt)
        history.append(row)
        maes = " ".join(f"{k} {v:.3f}" for k, v in row.get("held_out_mae", {}).items())
        print(f"epoch {epoch:2d}  train {row['train_loss']:.5f}  val {val_loss:.5f}  "
              f"lr {row['lr']:.2e}  {row['seconds']:.0f} s  held-out MAE: {maes}", flush=True)
    net.load_state_dict(best_state)
    result = {"implementation": f"PyTorch {torch.__version__}", "args": vars(a),
              "train_frames": len(tr), "val_frames": len(val), "train_seconds": train_s,
              "images_per_s": len(tr) * a.epochs / train_s, "history": history}
    if xt is not None:
        result["best_epoch_held_out_mae"] = enc.mae(enc.decode(predict(net, xt, torch)), yt)
        print("kept epoch (best validation loss): held-out MAE " + " ".join(
            f"{k} {v:.3f}" for k, v in result["best_epoch_held_out_mae"].items()))
    print(f"training {train_s:.0f} s, {result['images_per_s']:.0f} images/s", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
