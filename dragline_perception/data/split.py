"""Deterministic train/test splits, optionally stratified.

The thesis (4.2) kept 2100 of its 2400 images for training and 300 (12.5 %) for testing,
balanced across the 18 classes; :func:`split_annotations` does the same by default.

A split is a function of the number of items, the test fraction, the seed and the strata
only: the same call always gives the same split, and each part keeps the items' order.
Stratified, each stratum gives the test part its share of the test count (largest
remainders, so the total is exactly ``round(n * test_fraction)``). For multi-label images
the stratum is the image's rarest class (:func:`rarest_class_strata`), the usual way to keep
rare classes in both parts.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from typing import TypeVar

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation

__all__ = [
    "THESIS_TEST_FRACTION",
    "rarest_class_strata",
    "split_annotations",
    "split_indices",
    "train_test_split",
]

T = TypeVar("T")

#: The thesis's test share: 300 of 2400 images (4.2).
THESIS_TEST_FRACTION = 300 / 2400


def _test_counts(sizes: np.ndarray, n_test: int, rng: np.random.Generator) -> np.ndarray:
    """Split ``n_test`` over strata of ``sizes`` in proportion, by largest remainders."""
    quota = sizes * (n_test / sizes.sum())
    counts = np.floor(quota).astype(np.int64)
    remainder = quota - counts
    tie_break = rng.random(len(sizes))
    order = np.lexsort((tie_break, -remainder))  # largest remainder first, ties at random
    counts[order[: n_test - counts.sum()]] += 1
    return counts


def split_indices(
    n: int, test_fraction: float, seed: int, strata: Sequence[int] | np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(train, test)`` of ``n`` items, each sorted ascending, ``round(n * f)`` in test.

    ``strata`` (one integer per item, optional) stratifies the split.
    """
    if not 0.0 <= test_fraction <= 1.0:
        raise ValueError(f"test_fraction must be in [0, 1], got {test_fraction}")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    rng = np.random.default_rng(seed)
    n_test = round(n * test_fraction)
    if strata is None:
        test = rng.permutation(n)[:n_test]
    else:
        strata = np.asarray(strata)
        if strata.shape != (n,):
            raise ValueError(f"strata must hold one value per item ({n}), got {strata.shape}")
        groups, inverse = np.unique(strata, return_inverse=True)
        members = [np.flatnonzero(inverse == g) for g in range(len(groups))]
        counts = _test_counts(np.array([len(m) for m in members]), n_test, rng)
        test = np.concatenate(
            [rng.permutation(m)[:k] for m, k in zip(members, counts, strict=True)]
            + [np.zeros(0, np.int64)]
        )
    is_test = np.zeros(n, dtype=bool)
    is_test[test] = True
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


def train_test_split(
    items: Sequence[T],
    test_fraction: float,
    seed: int,
    strata: Sequence[int] | np.ndarray | None = None,
) -> tuple[list[T], list[T]]:
    """Split ``items`` into ``(train, test)`` lists (see :func:`split_indices`)."""
    train, test = split_indices(len(items), test_fraction, seed, strata)
    return [items[i] for i in train], [items[i] for i in test]


def rarest_class_strata(label_sets: Sequence[Iterable[int]]) -> np.ndarray:
    """``(n,)`` int64: for each item, its class that is rarest over all items (-1 if none).

    Frequency counts the items a class appears in; ties go to the smaller class id.
    """
    sets = [set(int(v) for v in labels) for labels in label_sets]
    frequency = Counter(label for labels in sets for label in labels)
    return np.array(
        [min(labels, key=lambda c: (frequency[c], c)) if labels else -1 for labels in sets],
        dtype=np.int64,
    )


def split_annotations(
    annotations: Sequence[ImageAnnotation],
    test_fraction: float = THESIS_TEST_FRACTION,
    seed: int = 0,
    stratify: bool = True,
) -> tuple[list[ImageAnnotation], list[ImageAnnotation]]:
    """Split annotated images into ``(train, test)``, stratified by their rarest class."""
    strata = rarest_class_strata([a.labels for a in annotations]) if stratify else None
    return train_test_split(annotations, test_fraction, seed, strata)
