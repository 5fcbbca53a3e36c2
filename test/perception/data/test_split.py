"""Train/test splits: deterministic, exact sizes, stratified shares, thesis default."""

from __future__ import annotations

import numpy as np
import pytest

from dragline_perception.data.annotations import ImageAnnotation
from dragline_perception.data.split import (
    THESIS_TEST_FRACTION,
    rarest_class_strata,
    split_annotations,
    split_indices,
    train_test_split,
)


def test_split_is_deterministic_exact_disjoint_and_ordered() -> None:
    train, test = split_indices(101, 0.2, seed=3)
    again_train, again_test = split_indices(101, 0.2, seed=3)
    assert np.array_equal(train, again_train) and np.array_equal(test, again_test)
    assert len(test) == 20 and len(train) == 81
    assert np.array_equal(np.sort(np.concatenate([train, test])), np.arange(101))
    assert np.all(np.diff(train) > 0) and np.all(np.diff(test) > 0)
    assert not np.array_equal(split_indices(101, 0.2, seed=4)[1], test)


def test_items_keep_their_order() -> None:
    items = [f"img{i}" for i in range(10)]
    train, test = train_test_split(items, 0.3, seed=1)
    assert len(test) == 3 and sorted(train + test) == sorted(items)
    assert train == [i for i in items if i in train] and test == [i for i in items if i in test]


def test_stratified_split_gives_each_stratum_its_share() -> None:
    strata = np.repeat([0, 1, 2, 3], [50, 30, 15, 5])
    _, test = split_indices(100, 0.2, seed=0, strata=strata)
    assert len(test) == 20
    assert np.bincount(strata[test], minlength=4).tolist() == [10, 6, 3, 1]
    # Shares that do not divide evenly still add up to round(n * f), each within one.
    strata = np.repeat([0, 1, 2], [7, 7, 7])
    _, test = split_indices(21, 0.5, seed=2, strata=strata)
    counts = np.bincount(strata[test], minlength=3)
    assert counts.sum() == round(21 * 0.5) and set(counts) <= {3, 4}


@pytest.mark.parametrize("fraction", [0.0, 1.0])
def test_edge_fractions(fraction: float) -> None:
    train, test = split_indices(8, fraction, seed=0, strata=[0, 0, 1, 1, 2, 2, 3, 3])
    assert len(test) == round(8 * fraction) and len(train) == 8 - len(test)
    assert [len(part) for part in split_indices(0, 0.5, seed=0)] == [0, 0]


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match=r"test_fraction must be in \[0, 1\]"):
        split_indices(10, 1.5, seed=0)
    with pytest.raises(ValueError, match="one value per item"):
        split_indices(10, 0.5, seed=0, strata=[0, 1])


def test_rarest_class_strata() -> None:
    strata = rarest_class_strata([[4, 1], [1], [1, 2], [], [2, 4, 1]])
    # frequencies: class 1 in 4 images, 2 and 4 in 2 each (tie -> smaller id).
    assert strata.tolist() == [4, 1, 2, -1, 2]


def test_split_annotations_uses_the_thesis_share_and_keeps_rare_classes_in_both() -> None:
    def annotation(index: int, label: int) -> ImageAnnotation:
        return ImageAnnotation(f"{index}.png", 10, 10, [[0, 0, 5, 5]], [label])

    annotations = [annotation(i, 0) for i in range(64)] + [annotation(64 + i, 5) for i in range(16)]
    train, test = split_annotations(annotations, seed=0)
    assert THESIS_TEST_FRACTION == pytest.approx(0.125)
    assert len(test) == 10 and len(train) == 70
    assert sum(a.labels[0] == 5 for a in test) == 2  # 16 / 80 of the test part
    unstratified = split_annotations(annotations, seed=0, stratify=False)[1]
    assert len(unstratified) == 10
