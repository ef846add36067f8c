#!/usr/bin/env python3
"""The per-frame path in Python (OpenCV + scikit-image + PyTorch) next to `tacpalm bench frame`,
in the same run, on the same frames.

Stages, as src/frame_path.rs makes them: crop the 1920x1080 frame to the skin's disc ->
cv2.resize INTER_AREA to 128x128 -> cv2.adaptiveThreshold (mean, 61, 5) -> scikit-image SSIM
(Gaussian, sigma 1.5, population covariance) against the processed reference -> the contact
decision (threshold compare, the indentation rule's floor) -> on touching frames the CNN
(the shipped model set's shape: classifier, then one regressor; 5 conv blocks of widths
16,16,32,32,32 at each network's input side -- `cnn_input_px` and `cnn_regressor_input_px`
in tacpalm's JSON, 32x32 since 2026-12-17 -- after an area resize; random weights, eval mode, no_grad) -> the servo's
command (a pose correction in the palm frame). Both sides on one thread (run this under
`taskset -c 0`; the tacpalm side is started by this script).

    pip install numpy opencv-python-headless scikit-image torch
    taskset -c 0 python3 bench/frame_path.py [--frames 300] [--scene S] [--json out.json]

The Python side makes a single estimate (classifier, then one regressor): compare it with a
scene whose `perception` has `mirror: false` (the default scene, scenes/grasp_egg.ron, averages
over the frame's mirror images, four times the regressions).

Prints each stage's median for both and the ratio Python / tacpalm (higher: tacpalm faster).
"""

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time


def python_path(folder, frames, px, regressor_px):
    import cv2
    import numpy as np
    import torch
    from skimage.metrics import structural_similarity
    from torch import nn

    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    with open(os.path.join(folder, "settings.json")) as f:
        settings = json.load(f)
    pre = settings["preprocessing"]
    c, r, t = pre["crop"], pre["resize"], pre["threshold"]
    threshold = settings["threshold"]

    def preprocess(raw):
        crop = raw[c["y"]:c["y"] + c["height"], c["x"]:c["x"] + c["width"]]
        small = cv2.resize(crop, (r["width"], r["height"]), interpolation=cv2.INTER_AREA)
        return cv2.adaptiveThreshold(small, 255, cv2.ADAPTIVE_THRESH_MEAN_C,
                                     cv2.THRESH_BINARY, t["block"], t["offset"])

    def net(outputs, px):
        torch.manual_seed(outputs)
        layers, c_in = [], 1
        for ch in (16, 16, 32, 32, 32):
            layers += [nn.Conv2d(c_in, ch, 3, padding=1), nn.BatchNorm2d(ch), nn.ELU(),
                       nn.MaxPool2d(2)]
            c_in = ch
        return nn.Sequential(*layers, nn.Flatten(), nn.Linear(c_in * (px // 32) ** 2, 64), nn.ELU(),
                             nn.Linear(64, outputs)).eval()

    classifier, regressor = net(7, px), net(3, regressor_px)
    read = lambda name: cv2.imread(os.path.join(folder, name), cv2.IMREAD_GRAYSCALE)
    reference = preprocess(read("reference.png"))
    contacts = [read(f"contact_{i}.png") for i in range(4)]
    times = {k: [] for k in ("preprocess", "ssim", "decide", "cnn", "command")}
    frame_ms, touching_ms = [], []
    with torch.no_grad():
        for i in range(frames + 20):
            raw = contacts[i % len(contacts)]
            t0 = time.perf_counter()
            processed = preprocess(raw)
            t1 = time.perf_counter()
            ssim = structural_similarity(processed, reference, gaussian_weights=True, sigma=1.5,
                                         use_sample_covariance=False, data_range=255)
            t2 = time.perf_counter()
            contact = ssim < threshold
            floor = max(-95.0, -40.0 - 4.0)
            target = None if contact else (300.0, 0.0, floor, 0.0)
            t3 = time.perf_counter()
            tensor = lambda side: torch.from_numpy(cv2.resize(
                processed, (side, side), interpolation=cv2.INTER_AREA).astype(np.float32)
                / 255.0)[None, None]
            x = tensor(px)
            klass = int(classifier(x).argmax(1))
            out = regressor(x if regressor_px == px else tensor(regressor_px))[0].numpy()
            t4 = time.perf_counter()
            yaw = math.degrees(math.atan2(float(out[2]), 1.0))
            s, co = math.sin(math.radians(yaw)), math.cos(math.radians(yaw))
            command = (300.0 + co * out[0] - s * out[1], 0.0 + s * out[0] + co * out[1], -32.0,
                       yaw, klass, target)
            t5 = time.perf_counter()
            if i < 20:
                continue
            for k, (a, b) in zip(times, [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5)]):
                times[k].append((b - a) * 1e3)
            frame_ms.append((t3 - t0) * 1e3)
            touching_ms.append((t5 - t0) * 1e3)
            del command
    import skimage
    return {
        "implementation": f"OpenCV {cv2.__version__}, scikit-image {skimage.__version__}, "
                          f"PyTorch {torch.__version__}",
        "stages": [{"stage": k, "median_ms": statistics.median(v),
                    "p90_ms": sorted(v)[round((len(v) - 1) * 0.9)]} for k, v in times.items()],
        "frame_ms": statistics.median(frame_ms),
        "touching_frame_ms": statistics.median(touching_ms),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--binary", default="target/release/tacpalm")
    ap.add_argument("--scene", help="scene for `tacpalm bench frame` (its default if not given)")
    ap.add_argument("--json", help="write both results here")
    a = ap.parse_args()
    if not os.path.exists(a.binary):
        subprocess.run(["cargo", "build", "--release"], check=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "frame.json")
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        cmd = [a.binary, "bench", "frame", "--frames", str(a.frames), "--json", out,
               "--frames-out", tmp]
        if a.scene:
            cmd += ["--scene", a.scene]
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        with open(out) as f:
            ours = json.load(f)
        theirs = python_path(tmp, a.frames, ours["cnn_input_px"],
                             ours.get("cnn_regressor_input_px", ours["cnn_input_px"]))
    print(f"{'stage':<16}{'tacpalm ms':>12}{'Python ms':>12}{'Python / tacpalm':>18}")
    rows = [(s["stage"], s["median_ms"], p["median_ms"])
            for s, p in zip(ours["stages"], theirs["stages"])]
    rows += [("frame", ours["frame_ms"], theirs["frame_ms"]),
             ("touching frame", ours["touching_frame_ms"], theirs["touching_frame_ms"])]
    for name, o, p in rows:
        ratio = p / o if o > 0 else float("inf")
        print(f"{name:<16}{o:>12.3f}{p:>12.3f}{ratio:>17.1f}x")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"tacpalm": ours, "python": theirs}, f, indent=2)


if __name__ == "__main__":
    sys.exit(main())
