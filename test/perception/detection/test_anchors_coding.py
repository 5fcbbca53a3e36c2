"""Anchors and box coding against hand-computed values (SSD paper formulas, thesis 4.25-4.26)."""

import math

import pytest
import torch

from dragline_perception.detection.anchors import (
    anchor_scales,
    anchors_per_layer,
    generate_anchors,
)
from dragline_perception.detection.box_coding import BoxCoder
from dragline_perception.detection.model import feature_map_sizes


def test_scales_are_linear_from_0_2_to_0_95():
    # s_k = 0.2 + 0.15 (k - 1) for six layers, by hand: 0.2, 0.35, 0.5, 0.65, 0.8, 0.95
    assert anchor_scales(6, 0.2, 0.95) == pytest.approx([0.2, 0.35, 0.5, 0.65, 0.8, 0.95, 1.0])


def test_feature_map_sizes_of_ssd300():
    assert feature_map_sizes(300) == [19, 10, 5, 3, 2, 1]


def test_one_cell_anchors_by_hand():
    anchors = generate_anchors([1], aspect_ratios=(1 / 3, 0.5, 1.0, 2.0, 3.0), min_scale=0.2)
    # One layer: scale 0.2, the extra square box sqrt(0.2 * 1.0). Centre (0.5, 0.5).
    expected = [
        (0.2 * math.sqrt(1 / 3), 0.2 / math.sqrt(1 / 3)),
        (0.2 * math.sqrt(0.5), 0.2 / math.sqrt(0.5)),
        (0.2, 0.2),
        (0.2 * math.sqrt(2), 0.2 / math.sqrt(2)),
        (0.2 * math.sqrt(3), 0.2 / math.sqrt(3)),
        (math.sqrt(0.2), math.sqrt(0.2)),
    ]
    assert anchors.shape == (6, 4)
    assert torch.allclose(anchors[:, :2], torch.full((6, 2), 0.5))
    assert torch.allclose(anchors[:, 2:], torch.tensor(expected, dtype=torch.float32))


def test_anchor_order_is_row_then_column_then_shape():
    anchors = generate_anchors([2], aspect_ratios=(1.0,), min_scale=0.5, max_scale=0.5)
    centres = anchors[::2, :2]  # 2 anchors per cell
    assert torch.allclose(
        centres, torch.tensor([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])
    )


def test_total_anchor_count_ssd300():
    sizes = feature_map_sizes(300)
    assert generate_anchors(sizes).shape[0] == 6 * sum(s * s for s in sizes) == 3000


def test_small_anchors_follow_the_six_on_the_lowest_layer_only():
    # Two layers of 2 and 1 cells: the lowest gets, after its six, 0.1 x (sqrt r, 1 / sqrt r)
    # boxes for r = 0.5, 1, 2 at each of its 4 cells; the upper one keeps six.
    anchors = generate_anchors(
        [2, 1], min_scale=0.2, max_scale=0.95, small_scale=0.1, small_ratios=(0.5, 1.0, 2.0)
    )
    assert anchors.shape == (4 * 9 + 1 * 6, 4)
    lowest = anchors[: 4 * 9].reshape(4, 9, 4)
    small = torch.tensor(
        [(0.1 * math.sqrt(0.5), 0.1 / math.sqrt(0.5)), (0.1, 0.1),
         (0.1 * math.sqrt(2), 0.1 / math.sqrt(2))]
    )  # fmt: skip
    assert torch.allclose(lowest[:, 6:, 2:], small.expand(4, 3, 2))
    assert torch.allclose(lowest[:, 6:, :2], lowest[:, :3, :2])  # same cell centres
    plain = generate_anchors([2, 1], min_scale=0.2, max_scale=0.95)
    assert torch.equal(lowest[:, :6], plain[:24].reshape(4, 6, 4))
    assert torch.equal(anchors[36:], plain[24:])
    assert anchors_per_layer(2, (1 / 3, 0.5, 1.0, 2.0, 3.0), (0.5, 1.0, 2.0)) == [9, 6]
    with pytest.raises(ValueError, match="small_scale"):
        generate_anchors([2], min_scale=0.2, small_scale=0.3, small_ratios=(1.0,))


def test_small_anchor_config_is_checked():
    from dragline_perception.detection.config import DragNetConfig
    from dragline_perception.errors import ConfigError

    with pytest.raises(ConfigError, match="small_anchor_scale"):
        DragNetConfig(small_anchor_scale=0.25, small_anchor_ratios=(1.0,))
    with pytest.raises(ConfigError, match="small_anchor_ratios"):
        DragNetConfig(small_anchor_ratios=(-1.0,))
    # a checkpoint written before these keys existed reads as having none
    old = DragNetConfig().to_dict()
    del old["small_anchor_scale"], old["small_anchor_ratios"]
    assert DragNetConfig.from_dict(old) == DragNetConfig()


def test_encode_by_hand_and_round_trip():
    coder = BoxCoder((10.0, 10.0, 5.0, 5.0))
    anchor = torch.tensor([[0.5, 0.5, 0.2, 0.4]])
    box = torch.tensor([[0.55, 0.4, 0.4, 0.2]])
    code = coder.encode(box, anchor)
    # eq 4.25: (0.55 - 0.5) / 0.2 * 10 = 2.5; (0.4 - 0.5) / 0.4 * 10 = -2.5
    # eq 4.26: 5 log(0.4 / 0.2) = 5 log 2; 5 log(0.2 / 0.4) = -5 log 2
    assert torch.allclose(code, torch.tensor([[2.5, -2.5, 5 * math.log(2), -5 * math.log(2)]]))
    assert torch.allclose(coder.decode(code, anchor), box, atol=1e-6)
    generator = torch.Generator().manual_seed(0)
    anchors = torch.rand(100, 4, generator=generator) * 0.5 + 0.1
    boxes = torch.rand(100, 4, generator=generator) * 0.5 + 0.1
    assert torch.allclose(coder.decode(coder.encode(boxes, anchors), anchors), boxes, atol=1e-5)


def test_unscaled_coder_is_eq_4_25_as_printed():
    coder = BoxCoder((1.0, 1.0, 1.0, 1.0))
    code = coder.encode(torch.tensor([[0.3, 0.3, 0.1, 0.1]]), torch.tensor([[0.2, 0.2, 0.2, 0.2]]))
    assert torch.allclose(code, torch.tensor([[0.5, 0.5, math.log(0.5), math.log(0.5)]]))


def test_bad_scale_factors_rejected():
    with pytest.raises(ValueError, match="4 positive"):
        BoxCoder((1.0, 1.0, 0.0, 1.0))
