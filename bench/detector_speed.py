"""DragNet speed on this CPU: a batch of two 300x300 frames, eager vs exported vs OpenCV DNN.

    .venv/bin/python bench/detector_speed.py [--model PATH] [--iterations 100] [--threads 2]

Times the whole detection call (pre-processing, network, decoding and NMS) for each backend of
dragline_perception.detection.detector on the same two synthetic frames, one backend after the
other in this one process: ``eager`` (torch module), ``torchscript`` (the traced export) and
``opencv`` (the ONNX export in OpenCV's DNN module). Checks first that all three give the same
raw outputs. Ends with one JSON line: images_per_s_* per backend, p50_ms and p99_ms (per
batch, of the fastest backend, named in "fastest"), input_size, threads.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import torch  # noqa: E402

from dragline_perception.data.synthetic import generate_scene  # noqa: E402
from dragline_perception.detection.detector import BUNDLED_MODEL, Detector  # noqa: E402
from dragline_perception.detection.export import max_output_difference  # noqa: E402
from dragline_perception.detection.model import load_model  # noqa: E402


def time_backend(detector: Detector, frames, iterations: int, warmup: int = 5) -> np.ndarray:
    for _ in range(warmup):
        detector.detect(frames)
    times = np.empty(iterations)
    for i in range(iterations):
        start = time.perf_counter()
        detector.detect(frames)
        times[i] = time.perf_counter() - start
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=str(BUNDLED_MODEL), help="DragNet checkpoint")
    parser.add_argument("--iterations", type=int, default=100, help="timed batches per backend")
    parser.add_argument("--threads", type=int, default=2, help="torch and OpenCV threads")
    parser.add_argument("--frame-size", type=int, default=300, help="frame side in pixels")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    model = load_model(args.model)
    frames = [generate_scene(seed, args.frame_size, args.frame_size)[0] for seed in (1, 2)]
    detectors = {name: Detector(model, name, "cpu") for name in ("eager", "torchscript", "opencv")}
    reference = detectors["eager"].raw_outputs(frames)
    for name in ("torchscript", "opencv"):
        diff = max_output_difference(reference, detectors[name].raw_outputs(frames))
        print(f"{name}: max |output - eager| = {diff:.2e}")
        if diff > 1e-3:
            raise SystemExit(f"{name} disagrees with eager by {diff}")
    figures: dict[str, object] = {}
    latencies = {}
    for name, detector in detectors.items():
        times = time_backend(detector, frames, args.iterations)
        rate = len(frames) / times.mean()
        latencies[name] = times
        figures[f"images_per_s_{'exported' if name == 'torchscript' else name}"] = round(rate, 1)
        if name == "opencv":
            figures["images_per_s_opencv_dnn"] = figures.pop("images_per_s_opencv")
        print(
            f"{name:12s} {rate:7.1f} images/s  p50 {1e3 * np.median(times):6.1f} ms  "
            f"p99 {1e3 * np.percentile(times, 99):6.1f} ms per batch of {len(frames)}"
        )
    fastest = min(latencies, key=lambda n: np.median(latencies[n]))
    figures.update(
        {
            "p50_ms": round(1e3 * float(np.median(latencies[fastest])), 2),
            "p99_ms": round(1e3 * float(np.percentile(latencies[fastest], 99)), 2),
            "p50_ms_eager": round(1e3 * float(np.median(latencies["eager"])), 2),
            "p99_ms_eager": round(1e3 * float(np.percentile(latencies["eager"], 99)), 2),
            "fastest": fastest,
            "batch": len(frames),
            "frame_size": args.frame_size,
            "input_size": model.config.input_size,
            "width_multiplier": model.config.width_multiplier,
            "threads": args.threads,
            "model": str(args.model),
        }
    )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
