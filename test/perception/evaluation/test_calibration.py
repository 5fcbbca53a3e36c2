"""Per-class Platt scaling recovers a known calibration and labels true positives."""

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.evaluation.calibration import fit_platt, true_positive_flags


def test_fit_recovers_a_known_per_class_calibration():
    rng = np.random.default_rng(0)
    detections, hits = [], []
    truth = {0: (1.0, -2.0), 1: (0.5, 1.0)}  # (slope, intercept) per class
    for label, (slope, intercept) in truth.items():
        logits = rng.normal(0.0, 2.0, 20_000)
        chance = 1 / (1 + np.exp(-(slope * logits + intercept)))
        scores = 1 / (1 + np.exp(-logits))
        detections.append(
            ImageDetections(np.zeros((len(scores), 4)), scores, np.full(len(scores), label))
        )
        hits.append(rng.random(len(scores)) < chance)
    slopes, intercepts = fit_platt(detections, hits, num_classes=3)
    assert np.allclose(slopes[:2], [1.0, 0.5], atol=0.05)
    assert np.allclose(intercepts[:2], [-2.0, 1.0], atol=0.08)
    assert (slopes[2], intercepts[2]) == (1.0, 0.0)  # no detections: identity


def test_true_positive_flags_need_the_own_class():
    truth = ImageAnnotation("a", 100, 100, [[0, 0, 50, 50], [50, 50, 100, 100]], [0, 1])
    found = ImageDetections(
        np.array([[0, 0, 50, 50], [1, 1, 50, 50], [50, 50, 100, 100]], dtype=float),
        np.array([0.9, 0.5, 0.8]),
        np.array([0, 0, 2]),
    )
    (flags,) = true_positive_flags([truth], [found])
    assert flags.tolist() == [True, False, False]  # a duplicate, and a wrong class
