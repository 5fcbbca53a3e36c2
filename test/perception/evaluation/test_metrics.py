"""Box overlaps, VOC AP/mAP, the Figure 4.16 confusion matrix and the 4.6.2 video protocol,
checked against cases computed by hand."""

import numpy as np
import pytest

from dragline_perception.core.boxes import BoxError
from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES, NUM_CLASSES, class_id
from dragline_perception.evaluation import (
    PHASES,
    UNDETECTED,
    EvaluationError,
    VideoFrame,
    average_precision,
    box_area,
    confusion_matrix,
    detection_rate_by_phase,
    detection_rate_by_size,
    pairwise_ioa,
    pairwise_iou,
    ranked_precision_recall,
    sample_frames,
    voc_map,
)

BUCKET = class_id("Dragline Bucket")
DRAGLINE = class_id("Dragline")
DOZER = class_id("Dozer")
GRADER = class_id("Grader")


def gt(boxes, labels, difficult=None, name="img", width=200, height=100) -> ImageAnnotation:
    return ImageAnnotation(name, width, height, np.array(boxes, float), labels, difficult)


def det(boxes=(), scores=(), labels=()) -> ImageDetections:
    return ImageDetections(np.array(boxes, float), scores, labels)


# --- box ops ----------------------------------------------------------------------------------


def test_iou_and_ioa_by_hand():
    a = np.array([[0, 0, 10, 10], [0, 0, 20, 10]], float)
    b = np.array([[5, 0, 15, 10], [0, 0, 10, 10], [50, 50, 60, 60]], float)
    # a0 & b0: 5x10 = 50, union 100 + 100 - 50 = 150; a1 (20x10) holds b0 and b1 whole:
    # 100, union 200 + 100 - 100 = 200.
    expected_iou = [[1 / 3, 1.0, 0.0], [100 / 200, 100 / 200, 0.0]]
    np.testing.assert_allclose(pairwise_iou(a, b), expected_iou)
    np.testing.assert_allclose(pairwise_iou(b, a), np.transpose(expected_iou))
    # IoA divides by the first argument's area: a1 (200 px^2) is half covered by b1.
    np.testing.assert_allclose(pairwise_ioa(a, b), [[0.5, 1.0, 0.0], [0.5, 0.5, 0.0]])
    np.testing.assert_allclose(pairwise_ioa(b[1:2], a[1:2]), [[1.0]])
    np.testing.assert_allclose(box_area(a), [100.0, 200.0])


def test_box_ops_empty_and_bad_shapes():
    assert pairwise_iou(np.zeros((0, 4)), np.ones((3, 4))).shape == (0, 3)
    assert pairwise_ioa(np.array([[0, 0, 1, 1]]), np.zeros((0, 4))).shape == (1, 0)
    # Degenerate boxes score 0 instead of dividing by zero.
    assert pairwise_iou(np.array([[1, 1, 1, 1]]), np.array([[1, 1, 1, 1]]))[0, 0] == 0.0
    with pytest.raises(BoxError, match=r"shape \(N, 4\)"):  # the shared core's error
        pairwise_iou(np.zeros((2, 3)), np.zeros((1, 4)))


# --- average precision ------------------------------------------------------------------------


def test_perfect_detector_has_ap_one():
    truths = [
        gt([[0, 0, 10, 10], [20, 20, 40, 40]], [DOZER, BUCKET]),
        gt([[5, 5, 50, 50]], [DOZER]),
    ]
    found = [det(t.boxes, np.linspace(0.9, 0.6, len(t)), t.labels) for t in truths]
    result = voc_map(truths, found)
    assert result.mean_ap == 1.0
    assert result.average_precision[DOZER] == 1.0 and result.average_precision[BUCKET] == 1.0
    assert result.num_ground_truth[DOZER] == 2
    assert np.isnan(result.average_precision[GRADER])  # no ground truth: no AP, not in mAP
    assert voc_map(truths, found, use_11_point=True).mean_ap == 1.0


def _ranked_case():
    """One class, 4 positives; ranked detections TP, FP, TP, TP, FP(duplicate); b2 missed."""
    truths = [
        gt([[0, 0, 10, 10], [50, 50, 60, 60]], [DOZER, DOZER], name="a"),
        gt([[0, 0, 20, 20], [30, 30, 40, 40]], [DOZER, DOZER], name="b"),
    ]
    found = [
        det([[0, 0, 10, 10], [50, 50, 60, 60], [1, 0, 11, 10]], [0.9, 0.6, 0.5], [DOZER] * 3),
        det([[70, 70, 80, 80], [0, 0, 20, 20]], [0.8, 0.7], [DOZER] * 2),
    ]
    return truths, found


def test_ranked_list_ap_by_hand():
    # Ranked: TP FP TP TP FP, 4 positives.
    # precision 1, 1/2, 2/3, 3/4, 3/5; recall .25, .25, .5, .75, .75.
    # All-point: envelope 1 on (0, .25], .75 on (.25, .5] and (.5, .75], 0 after:
    #   AP = .25 * 1 + .25 * .75 + .25 * .75 = 0.625.
    # 11-point: p_interp = 1 at r = 0, .1, .2; .75 at .3 ... .7 (5 levels); 0 at .8, .9, 1:
    #   AP = (3 * 1 + 5 * .75) / 11 = 6.75 / 11 = 0.613636...
    recall, precision = ranked_precision_recall([True, False, True, True, False], 4)
    np.testing.assert_allclose(recall, [0.25, 0.25, 0.5, 0.75, 0.75])
    np.testing.assert_allclose(precision, [1, 1 / 2, 2 / 3, 3 / 4, 3 / 5])
    assert average_precision(recall, precision) == pytest.approx(0.625)
    assert average_precision(recall, precision, use_11_point=True) == pytest.approx(6.75 / 11)
    # The same ranked list from boxes: the 0.5 detection duplicates a matched object (FP).
    truths, found = _ranked_case()
    result = voc_map(truths, found)
    assert result.average_precision[DOZER] == pytest.approx(0.625)
    assert result.mean_ap == pytest.approx(0.625)
    assert result.num_ground_truth[DOZER] == 4 and result.num_detections[DOZER] == 5
    assert voc_map(truths, found, use_11_point=True).mean_ap == pytest.approx(6.75 / 11)


def test_duplicates_are_false_positives():
    truths = [gt([[0, 0, 10, 10]], [DOZER])]
    # One object, three hits on it: TP, FP, FP -> precision 1, .5, 1/3 at recall 1: AP 1
    # (duplicates ranked after the last TP do not lower the envelope).
    found = [det([[0, 0, 10, 10]] * 3, [0.9, 0.8, 0.7], [DOZER] * 3)]
    assert voc_map(truths, found).mean_ap == 1.0
    # Object 2 undetected, duplicate of object 1 ranked second: TP, FP -> recall .5, AP .5.
    truths = [gt([[0, 0, 10, 10], [100, 0, 110, 10]], [DOZER, DOZER])]
    found = [det([[0, 0, 10, 10], [0, 0, 10, 10]], [0.9, 0.8], [DOZER, DOZER])]
    assert voc_map(truths, found).mean_ap == pytest.approx(0.5)


def test_greedy_match_falls_back_to_next_unmatched_object():
    # Two overlapping objects; both detections best overlap g1 (IoU 1), the second one then
    # takes g2 (IoU 80 / 120 = 0.667 >= 0.5): two TPs, AP 1.
    truths = [gt([[0, 0, 10, 10], [2, 0, 12, 10]], [DOZER, DOZER])]
    found = [det([[0, 0, 10, 10], [0, 0, 10, 10]], [0.9, 0.8], [DOZER, DOZER])]
    assert voc_map(truths, found).mean_ap == 1.0


def test_iou_threshold_is_inclusive_and_wrong_class_is_fp():
    truths = [gt([[0, 0, 10, 10]], [DOZER])]
    half = [det([[0, 0, 10, 5]], [0.9], [DOZER])]  # IoU exactly 50 / 100
    assert voc_map(truths, half).mean_ap == 1.0
    assert voc_map(truths, half, iou_threshold=0.51).mean_ap == 0.0
    wrong = [det([[0, 0, 10, 10]], [0.9], [GRADER])]
    result = voc_map(truths, wrong)
    assert result.average_precision[DOZER] == 0.0
    assert np.isnan(result.average_precision[GRADER]) and result.num_detections[GRADER] == 1


def test_difficult_ground_truth_neither_counts_nor_penalises():
    truths = [
        gt([[0, 0, 10, 10], [50, 0, 60, 10]], [DOZER, DOZER], difficult=[False, True]),
        gt([[0, 0, 10, 10]], [BUCKET], difficult=[True]),
    ]
    # The difficult dozer's detection outranks the real one: ignored, so AP stays 1.
    found = [
        det([[50, 0, 60, 10], [50, 0, 60, 10], [0, 0, 10, 10]], [0.95, 0.9, 0.8], [DOZER] * 3),
        det([[0, 0, 10, 10]], [0.9], [BUCKET]),
    ]
    result = voc_map(truths, found)
    assert result.num_ground_truth[DOZER] == 1
    assert result.average_precision[DOZER] == 1.0
    assert np.isnan(result.average_precision[BUCKET])  # only difficult objects: not scored
    assert result.mean_ap == 1.0
    # Without the difficult flags the two hits on the second dozer are TP then duplicate FP.
    plain = [gt(t.boxes, t.labels) for t in truths]
    # Ranked TP, FP, TP over 2 positives: envelope 1 to recall .5, 2/3 to 1: AP 5/6.
    assert voc_map(plain, found).average_precision[DOZER] == pytest.approx(5 / 6)


def test_empty_inputs():
    truths = [gt([[0, 0, 10, 10]], [DOZER]), gt([], [])]
    none_found = [det(), det()]
    assert voc_map(truths, none_found).mean_ap == 0.0
    # Detections in an image without ground truth are false positives.
    stray = [det(), det([[0, 0, 10, 10]], [0.9], [DOZER])]
    assert voc_map(truths, stray).mean_ap == 0.0
    nothing = voc_map([], [])
    assert np.isnan(nothing.mean_ap) and np.all(np.isnan(nothing.average_precision))
    assert average_precision(np.zeros(0), np.zeros(0)) == 0.0


def test_bad_inputs_are_named():
    truths = [gt([[0, 0, 10, 10]], [DOZER])]
    with pytest.raises(EvaluationError, match="1 ground-truth images but 0"):
        voc_map(truths, [])
    with pytest.raises(EvaluationError, match="detections label 18"):
        confusion_matrix(truths, [det([[0, 0, 1, 1]], [0.9], [NUM_CLASSES])])
    with pytest.raises(EvaluationError, match="iou_threshold"):
        voc_map(truths, [det()], iou_threshold=0.0)


# --- confusion matrix -------------------------------------------------------------------------


def test_wrong_class_and_missing_land_in_their_cells():
    truths = [gt([[0, 0, 10, 10], [50, 0, 60, 10], [100, 0, 110, 10]], [DOZER, BUCKET, BUCKET])]
    found = [
        det(
            [[0, 0, 10, 10], [50, 0, 60, 10], [100, 0, 110, 10]],
            [0.9, 0.8, 0.3],  # the last is below the 0.5 score threshold
            [GRADER, BUCKET, BUCKET],
        )
    ]
    result = confusion_matrix(truths, found)
    undetected = result.column_names.index(UNDETECTED)
    assert result.matrix.shape == (NUM_CLASSES, NUM_CLASSES + 1) and undetected == NUM_CLASSES
    assert result.matrix[DOZER, GRADER] == 1
    assert result.matrix[BUCKET, BUCKET] == 1 and result.matrix[BUCKET, undetected] == 1
    assert result.matrix.sum() == 3 and result.num_undetected == 1
    assert result.class_accuracy[DOZER] == 0.0 and result.class_accuracy[BUCKET] == 0.5
    # detected as any class: the dozer (taken for a grader) was detected, one bucket of two
    assert result.class_detection_rate[DOZER] == 1.0 and result.class_detection_rate[BUCKET] == 0.5
    assert np.isnan(result.class_detection_rate[GRADER])
    assert result.precision[GRADER] == 0.0 and np.isnan(result.recall[GRADER])
    assert result.accuracy == pytest.approx(1 / 3)
    assert result.detection_rate == pytest.approx(2 / 3)
    # A score equal to the threshold is kept.
    assert confusion_matrix(truths, found, score_threshold=0.3).num_undetected == 0


def test_assignment_is_one_to_one_greedy_by_score():
    # Three detections on g1's box, which overlaps g1 (IoU 1) and g2 (IoU 80 / 120 = 0.67).
    # By score: the 0.9 dozer claims g1; the 0.7 bucket finds g1 claimed and takes g2; the
    # 0.6 grader finds both claimed and is left over (a false positive for Grader).
    truths = [gt([[0, 0, 10, 10], [2, 0, 12, 10]], [DOZER, BUCKET])]
    found = [
        det(
            [[0, 0, 10, 10]] * 3,
            [0.6, 0.9, 0.7],
            [GRADER, DOZER, BUCKET],
        )
    ]
    result = confusion_matrix(truths, found)
    assert result.matrix[DOZER, DOZER] == 1 and result.matrix[BUCKET, BUCKET] == 1
    assert result.num_detections[GRADER] == 1 and result.precision[GRADER] == 0.0
    assert result.detection_rate == 1.0


def test_a_correct_detection_is_not_lost_to_a_neighbour_it_overlaps_more():
    # A drill (g1, 10 x 10) stands on a formation (g2, 10 x 12). The drill detection d1 at
    # [0, 0, 10, 12] overlaps the formation exactly (IoU 1) and the drill at 100 / 120 = 0.83;
    # the formation detection d2 is on [0, 1, 10, 12], IoU 110 / 120 = 0.92 with the
    # formation and 90 / 120 = 0.75 with the drill. Class-agnostic greedy matching lets d1
    # (higher score) take the formation and d2 the drill: both objects off the diagonal.
    # Same class first puts both on it.
    fmn = class_id("Fmn_A")
    drill = class_id("Blast Drill")
    truths = [gt([[0, 0, 10, 10], [0, 0, 10, 12]], [drill, fmn])]
    found = [det([[0, 0, 10, 12], [0, 1, 10, 12]], [0.9, 0.8], [drill, fmn])]
    result = confusion_matrix(truths, found)
    assert result.matrix[drill, drill] == 1 and result.matrix[fmn, fmn] == 1
    assert result.mean_precision == 1.0 and result.detection_rate == 1.0
    # Without labels the assignment is the class-agnostic one: d1 takes g2, d2 takes g1.
    from dragline_perception.evaluation import match_detections

    boxes = truths[0].boxes
    assert match_detections(boxes, found[0].boxes, found[0].scores).tolist() == [1, 0]
    assert match_detections(
        boxes, found[0].boxes, found[0].scores, 0.5, truths[0].labels, found[0].labels
    ).tolist() == [0, 1]
    with pytest.raises(ValueError, match="both"):
        match_detections(boxes, found[0].boxes, found[0].scores, 0.5, truths[0].labels)


def test_detection_rate_25_undetected_of_288_is_913_percent():
    # 16 images with one object of every class each: 288 objects, the thesis's test size.
    boxes = [[10 * k, 0, 10 * k + 8, 8] for k in range(NUM_CLASSES)]
    labels = np.arange(NUM_CLASSES)
    truths = [gt(boxes, labels, name=f"img{i}") for i in range(16)]
    found = []
    for image in range(16):
        missed = np.arange(NUM_CLASSES) + NUM_CLASSES * image < 25  # the first 25 objects
        found.append(det(np.array(boxes)[~missed], np.full((~missed).sum(), 0.9), labels[~missed]))
    result = confusion_matrix(truths, found)
    assert result.num_objects == 288 and result.num_undetected == 25
    assert round(result.detection_rate, 4) == 0.9132
    assert result.accuracy == pytest.approx(263 / 288)
    assert result.mean_precision == 1.0


def test_precision_recall_by_hand():
    a, b, c, d = DOZER, GRADER, BUCKET, DRAGLINE
    truths = [gt([[0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10]], [a, a, a])]
    truths.append(gt([[0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10]], [b, b, d]))
    found = [
        det([[0, 0, 10, 10], [20, 0, 30, 10], [90, 0, 99, 10]], [0.9, 0.9, 0.9], [a, a, a]),
        det([[0, 0, 10, 10], [90, 0, 99, 10]], [0.9, 0.9], [b, c]),
    ]
    result = confusion_matrix(truths, found)
    # a: 3 GT, 3 detections, 2 TP -> P 2/3, R 2/3.  b: 2 GT, 1 detection (TP) -> P 1, R 1/2.
    # c: no GT, 1 stray detection -> P 0, R undefined, not present.  d: 1 GT, never
    # predicted -> P undefined (counts 0 in the mean), R 0.
    np.testing.assert_allclose(result.precision[[a, b, c]], [2 / 3, 1.0, 0.0])
    np.testing.assert_allclose(result.recall[[a, b, d]], [2 / 3, 0.5, 0.0])
    assert np.isnan(result.precision[d]) and np.isnan(result.recall[c])
    assert result.mean_precision == pytest.approx((2 / 3 + 1 + 0) / 3)
    assert result.mean_recall == pytest.approx((2 / 3 + 1 / 2 + 0) / 3)
    assert result.mean_class_accuracy == pytest.approx(7 / 18)  # equals recall per class


def test_confusion_difficult_and_empty():
    truths = [gt([[0, 0, 10, 10], [50, 0, 60, 10]], [DOZER, DOZER], difficult=[False, True])]
    found = [det([[50, 0, 60, 10]], [0.9], [DOZER])]
    counted = confusion_matrix(truths, found)
    assert counted.num_objects == 2 and counted.num_undetected == 1
    skipped = confusion_matrix(truths, found, count_difficult=False)
    assert skipped.num_objects == 1 and skipped.num_undetected == 1
    assert skipped.num_detections[DOZER] == 0 and np.isnan(skipped.precision[DOZER])
    empty = confusion_matrix([gt([], [])], [det()])
    assert empty.num_objects == 0 and np.isnan(empty.detection_rate)
    assert np.isnan(empty.mean_class_accuracy) and np.isnan(empty.mean_precision)


def test_detection_rate_by_size_uses_coco_bins_by_hand():
    """sqrt(area): 10 px (small), 40 and 50 px (medium), 100 px (large); the 50 px one is
    missed, the difficult small one is left out, a wrong-class hit still counts as detected."""
    truths = [
        gt(
            [[0, 0, 10, 10], [20, 0, 60, 40], [0, 0, 100, 100], [100, 0, 150, 50], [0, 0, 5, 5]],
            [DOZER, DOZER, GRADER, DOZER, DOZER],
            difficult=[False, False, False, False, True],
            width=300,
            height=300,
        )
    ]
    found = [det([[0, 0, 10, 10], [20, 0, 60, 40], [0, 0, 100, 100]], [0.9, 0.6, 0.4],
                 [DOZER, GRADER, GRADER])]  # fmt: skip
    by_size = detection_rate_by_size(truths, found, score_threshold=0.3)
    assert by_size["small"] == {"objects": 1, "detected": 1, "rate": 1.0}
    assert by_size["medium"] == {"objects": 2, "detected": 1, "rate": 0.5}
    assert by_size["large"] == {"objects": 1, "detected": 1, "rate": 1.0}
    strict = detection_rate_by_size(truths, found, score_threshold=0.5)  # drops the 0.4 one
    assert strict["large"]["detected"] == 0


# --- video protocol (4.6.2) -------------------------------------------------------------------


def test_sample_frames_at_0_2_fps():
    np.testing.assert_array_equal(sample_frames(np.arange(30.0)), [0, 5, 10, 15, 20, 25])
    # Any input order; indices come back in time order.
    times = np.arange(30.0)[::-1]
    np.testing.assert_array_equal(sample_frames(times), [29, 24, 19, 14, 9, 4])
    # First frame at or after each tick; a gap takes one frame once.
    np.testing.assert_array_equal(sample_frames([0, 1, 2, 12, 13]), [0, 3])
    np.testing.assert_array_equal(sample_frames(np.arange(0.5, 12), start_s=0.0), [0, 5, 10])
    # 30 fps times accumulated in floating point still hit 0, 5 and 10 s.
    np.testing.assert_array_equal(sample_frames(np.arange(301) * (1 / 30)), [0, 150, 300])
    assert sample_frames([]).size == 0
    with pytest.raises(EvaluationError, match="sample_rate_hz"):
        sample_frames([0.0], sample_rate_hz=0.0)


def _cycle_video(offset_s=0.0):
    """30 frames at 1 fps, six per phase; a bucket and the dragline in each frame.

    Only the sampled frames (t = 0, 5, ..., 25) carry detections, so sampling the wrong frame
    changes the counts. The bucket is missed at t = 5 and t = 20 and taken for the dragline
    at t = 25; the dragline itself is never detected.
    """
    boxes = [[0, 0, 10, 10], [50, 0, 90, 40]]
    frames = []
    for second in range(30):
        truth = gt(boxes, [BUCKET, DRAGLINE], name=f"t{second}")
        if second % 5 or second in (5, 20):
            found = det()
        else:
            found = det(boxes[:1], [0.9], [DRAGLINE if second == 25 else BUCKET])
        frames.append(VideoFrame(second + offset_s, PHASES[second // 6], truth, found))
    return frames


def test_detection_rate_by_phase_for_the_bucket():
    # Sampled: pre-load swing t = 0, 5; loading 10; hoisting 15; post-load swing 20;
    # dumping 25. Bucket detected at 0, 10, 15, 25 (as the dragline at 25).
    result = detection_rate_by_phase(_cycle_video(), class_name="Dragline Bucket")
    np.testing.assert_array_equal(result.sampled_indices, [0, 5, 10, 15, 20, 25])
    assert [s.phase for s in result.phases] == list(PHASES)
    assert [s.frames for s in result.phases] == [2, 1, 1, 1, 1]
    assert [s.objects for s in result.phases] == [2, 1, 1, 1, 1]
    assert [s.detection_rate for s in result.phases] == [0.5, 1.0, 1.0, 0.0, 1.0]
    assert result.phase("dumping").accuracy == 0.0
    assert result.overall.detected == 4 and result.overall.correct == 3
    # The time origin does not matter; ticks start at the first frame.
    shifted = detection_rate_by_phase(_cycle_video(offset_s=100.0), class_name="Dragline Bucket")
    assert shifted.as_dict()["phases"] == result.as_dict()["phases"]


def test_detection_rate_by_phase_all_classes_and_errors():
    result = detection_rate_by_phase(_cycle_video())
    pre_load = result.phase("pre-load swing")
    assert (pre_load.objects, pre_load.detected) == (4, 1)
    assert pre_load.detection_rate == 0.25
    with pytest.raises(EvaluationError, match="unknown phase 'swing'"):
        VideoFrame(0.0, "swing", gt([], []), det())
    with pytest.raises(EvaluationError, match="unknown class 'Bucket'"):
        detection_rate_by_phase(_cycle_video(), class_name="Bucket")
    empty = detection_rate_by_phase([])
    assert all(s.frames == 0 and np.isnan(s.detection_rate) for s in empty.phases)
    assert CLASS_NAMES[BUCKET] == "Dragline Bucket"


def test_safety_threshold_is_the_highest_meeting_the_rate_by_hand():
    """Four objects found at scores 0.9, 0.6, 0.3 and 0.12, plus a stray at 0.4: the detection
    rate is 4/4 up to 0.12, 3/4 to 0.3, 2/4 to 0.6. For 99 % the highest threshold is 0.12;
    for 75 % it is 0.3 (the grid is 0.01 apart); at 0.3 precision is 3/4 (the stray counts)."""
    from dragline_perception.training.evaluate import operating_point, safety_threshold

    boxes = [[0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10], [60, 0, 70, 10]]
    truths = [gt(boxes, [DOZER] * 4)]
    found = [
        det([*boxes, [80, 0, 90, 10]], [0.9, 0.6, 0.3, 0.12, 0.4], [DOZER] * 5),
    ]
    assert safety_threshold(truths, found, target=0.99) == pytest.approx(0.12)
    assert safety_threshold(truths, found, target=0.75) == pytest.approx(0.3)
    assert safety_threshold(truths, found, target=0.99, grid=(0.2, 0.5)) is None
    point = operating_point(truths, found, 0.3)
    assert point["detection_rate"] == pytest.approx(0.75)
    assert point["precision"] == pytest.approx(0.75) and point["recall"] == pytest.approx(0.75)
    assert point["objects"] == 4 and point["undetected"] == 1


def test_detection_rate_lower_bound_is_wilsons_by_hand():
    """Wilson's score bound (p + z^2/2n - z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.645
    for one-sided 95 %: 990 of 1000 -> 0.9833; it rises towards the rate as n grows."""
    from dragline_perception.training.evaluate import detection_rate_lower_bound

    z, n, p = 1.6448536269514722, 1000, 0.99
    by_hand = (p + z * z / (2 * n) - z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (
        1 + z * z / n
    )
    assert detection_rate_lower_bound(990, 1000, 0.95) == pytest.approx(by_hand, rel=1e-9)
    assert by_hand == pytest.approx(0.9833, abs=1e-4)
    assert detection_rate_lower_bound(9900, 10000, 0.95) > by_hand


def test_safety_threshold_with_confidence_needs_a_margin():
    """200 objects found at scores 0.9 (198 of them) and 0.3 (2): the bare rate is 100 % up
    to 0.3 and 99 % above it, so the bare 99 % rule picks 0.5 (the grid's top); with 95 %
    confidence 198/200 (lower bound 0.97) misses, and 200/200 (lower bound 0.987) misses
    too, so no threshold qualifies; with a 97.5 % target 0.3 does (200/200), 0.5 does not."""
    from dragline_perception.training.evaluate import safety_threshold

    boxes = [[10 * (k % 20), 10 * (k // 20), 10 * (k % 20) + 8, 10 * (k // 20) + 8]
             for k in range(200)]  # disjoint 8 px boxes filling the 200 x 100 image
    scores = [0.9] * 198 + [0.3] * 2
    truths = [gt(boxes, [DOZER] * 200)]
    found = [det(boxes, scores, [DOZER] * 200)]
    assert safety_threshold(truths, found, target=0.99) == pytest.approx(0.5)
    assert safety_threshold(truths, found, target=0.99, confidence=0.95) is None
    assert safety_threshold(truths, found, target=0.975, confidence=0.95) == pytest.approx(0.3)
