"""Figures and JSON for DragNet evaluation results (model cards, thesis Figure 4.16).

Plots are drawn on a bare :class:`matplotlib.figure.Figure` with the ``Agg`` canvas set
explicitly, so nothing here touches ``pyplot`` or the global backend, and no display is
needed. Matplotlib is imported only when a plot is made.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from dragline_perception.evaluation.confusion import ConfusionResult
from dragline_perception.evaluation.errors import EvaluationError
from dragline_perception.evaluation.voc import MapResult
from dragline_sim.files import atomic_path, write_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_class_metrics", "plot_confusion_matrix", "to_json", "write_json"]


class _Reportable(Protocol):
    def as_dict(self) -> dict[str, Any]: ...


def to_json(result: _Reportable, indent: int | None = 2) -> str:
    """``result.as_dict()`` as strict JSON (undefined rates are ``null``, never ``NaN``)."""
    return json.dumps(result.as_dict(), indent=indent, allow_nan=False)


def write_json(result: _Reportable, path: str | Path) -> Path:
    """Write :func:`to_json` of ``result`` to ``path`` (parents created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, to_json(result) + "\n", encoding="utf-8")
    return path


def _new_figure(width_in: float, height_in: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: str | Path, dpi: float) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
    return path


def _percent(value: float) -> str:
    return "-" if np.isnan(value) else f"{100.0 * value:.1f}"


def plot_confusion_matrix(result: ConfusionResult, path: str | Path, dpi: float = 120) -> Path:
    """Figure 4.16 as a PNG: counts per cell, an Undetected column, class accuracy at right.

    Cells are shaded by the fraction of their row (true class); empty cells show "-" as in
    the thesis. The title gives overall accuracy, mean class accuracy and detection rate.

    Args:
        result: from :func:`~dragline_perception.evaluation.confusion.confusion_matrix`.
        path: the PNG file to write (parents created).
        dpi: resolution in dots per inch.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    counts = result.matrix
    rows, columns = counts.shape
    totals = counts.sum(axis=1, keepdims=True)
    shares = np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)
    figure = _new_figure(3.0 + 0.5 * columns, 2.0 + 0.4 * rows)
    axes = figure.add_subplot()
    axes.imshow(shares, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
    for row in range(rows):
        for column in range(columns):
            count = int(counts[row, column])
            axes.text(
                column,
                row,
                str(count) if count else "-",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if shares[row, column] > 0.5 else "black",
            )
    axes.set_xticks(range(columns), result.column_names, rotation=90)
    axes.set_yticks(range(rows), result.class_names)
    axes.set_xlabel("Model prediction")
    axes.set_ylabel("Ground truth")
    axes.axvline(columns - 1.5, color="grey", linewidth=1.0)
    accuracy_axis = axes.twinx()
    accuracy_axis.set_ylim(axes.get_ylim())
    accuracy_axis.set_yticks(
        range(rows), [_percent(value) for value in result.class_accuracy], fontsize=8
    )
    accuracy_axis.set_ylabel("Class accuracy (%)")
    axes.set_title(
        f"IoU >= {result.iou_threshold:g}, score >= {result.score_threshold:g}: "
        f"accuracy {_percent(result.accuracy)}%, mean class accuracy "
        f"{_percent(result.mean_class_accuracy)}%, detection rate "
        f"{_percent(result.detection_rate)}% ({result.num_undetected} of "
        f"{result.num_objects} undetected)",
        fontsize=9,
    )
    return _save(figure, path, dpi)


def plot_class_metrics(
    path: str | Path,
    map_result: MapResult | None = None,
    confusion: ConfusionResult | None = None,
    dpi: float = 120,
) -> Path:
    """Per-class bar chart PNG: VOC AP (from ``map_result``), precision and recall (from
    ``confusion``), whichever are given. Undefined values (``nan``) are drawn as no bar.

    Args:
        path: the PNG file to write (parents created).
        map_result: from :func:`~dragline_perception.evaluation.voc.voc_map`.
        confusion: from :func:`~dragline_perception.evaluation.confusion.confusion_matrix`.
        dpi: resolution in dots per inch.
    """
    series: list[tuple[str, np.ndarray]] = []
    names: tuple[str, ...] | None = None
    if map_result is not None:
        names = map_result.class_names
        series.append((f"AP@{map_result.iou_threshold:g}", map_result.average_precision))
    if confusion is not None:
        if names is not None and names != confusion.class_names:
            raise EvaluationError("map_result and confusion use different label maps")
        names = confusion.class_names
        series.append((f"precision@{confusion.score_threshold:g}", confusion.precision))
        series.append((f"recall@{confusion.score_threshold:g}", confusion.recall))
    if names is None:
        raise EvaluationError("plot_class_metrics needs a map_result, a confusion, or both")
    figure = _new_figure(2.0 + 0.5 * len(names), 4.5)
    axes = figure.add_subplot()
    positions = np.arange(len(names), dtype=np.float64)
    width = 0.8 / len(series)
    for index, (label, values) in enumerate(series):
        heights = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0)
        axes.bar(positions + (index - (len(series) - 1) / 2) * width, heights, width, label=label)
    axes.set_xticks(positions, names, rotation=90)
    axes.set_ylim(0.0, 1.05)
    axes.set_ylabel("value")
    title = []
    if map_result is not None:
        title.append(f"mAP {_percent(map_result.mean_ap)}%")
    if confusion is not None:
        title.append(
            f"mean precision {_percent(confusion.mean_precision)}%, "
            f"mean recall {_percent(confusion.mean_recall)}%"
        )
    axes.set_title(", ".join(title), fontsize=9)
    axes.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return _save(figure, path, dpi)
