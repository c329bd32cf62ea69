"""Rendered-mask detection with injected faults, and outer ellipses from masks."""

from __future__ import annotations

import numpy as np
import pytest

from glance_say_bt.perception.detection import (
    DetectionNoise,
    Detector,
    RenderedMaskDetector,
    ellipse_from_mask,
    ellipses_from_detections,
)

LABELS = {3: ("cup", "cup"), 5: ("bowl", "bowl")}


def _seg() -> np.ndarray:
    seg = np.full((120, 160), -1, dtype=np.int32)
    seg[20:50, 30:60] = 3  # the cup: 30 x 30 px
    seg[60:100, 80:150] = 5  # the bowl: 70 x 40 px
    seg[0:5, 0:5] = 9  # the robot: not an object
    return seg


def test_every_known_object_is_found_with_its_box_and_key() -> None:
    det = RenderedMaskDetector(LABELS)
    assert isinstance(det, Detector)
    found = {d.key: d for d in det.detect(_seg())}
    assert set(found) == {"cup", "bowl"}
    assert found["cup"].box_xywh == (30, 20, 30, 30)
    assert found["bowl"].mask.sum() == 70 * 40


def test_the_outer_ellipse_holds_the_whole_mask() -> None:
    for d in RenderedMaskDetector(LABELS).detect(_seg()):
        ell = ellipse_from_mask(d.mask)
        ys, xs = np.nonzero(d.mask)
        assert all(ell.contains((float(x), float(y))) for x, y in zip(xs, ys, strict=True))
    rotated = np.zeros((200, 200), np.uint8)
    import cv2

    box = cv2.boxPoints(((100, 100), (80, 20), 30.0)).astype(np.int32)
    cv2.fillPoly(rotated, [box], 1)
    ell = ellipse_from_mask(rotated.astype(bool))
    assert max(ell.a, ell.b) == pytest.approx(81 / np.sqrt(2), rel=0.05)
    assert ellipse_from_mask(np.zeros((10, 10), bool)) is None


def test_injected_faults_miss_erode_invent_and_swap() -> None:
    assert RenderedMaskDetector(LABELS, DetectionNoise(miss_rate=1.0)).detect(_seg()) == []
    eroded = RenderedMaskDetector(LABELS, DetectionNoise(erosion_px=3)).detect(_seg())
    assert {d.key: int(d.mask.sum()) for d in eroded} == {"cup": 24 * 24, "bowl": 64 * 34}
    grown = RenderedMaskDetector(LABELS, DetectionNoise(erosion_px=-2)).detect(_seg())
    assert all(g.mask.sum() > 0 for g in grown)
    invented = RenderedMaskDetector(
        LABELS, DetectionNoise(false_positive_rate=3.0), rng=np.random.default_rng(1)
    )
    counts = [sum(d.key is None for d in invented.detect(_seg())) for _ in range(50)]
    assert 2.0 < np.mean(counts) < 4.0
    swapped = RenderedMaskDetector(LABELS, DetectionNoise(label_swap_rate=1.0)).detect(_seg())
    assert {d.key: d.label for d in swapped} == {"cup": "bowl", "bowl": "cup"}


def test_ellipses_by_key_skip_unkeyed_detections() -> None:
    det = RenderedMaskDetector(LABELS, DetectionNoise(false_positive_rate=2.0),
                               rng=np.random.default_rng(3))
    assert set(ellipses_from_detections(det.detect(_seg()))) == {"cup", "bowl"}


def test_bad_input_is_named() -> None:
    det = RenderedMaskDetector(LABELS)
    with pytest.raises(ValueError, match="integer segmentation"):
        det.detect(np.zeros((10, 10, 3), np.float32))
    assert det.detect(np.full((10, 10), -1, np.int32)) == []
    with pytest.raises(ValueError, match="miss_rate"):
        DetectionNoise(miss_rate=1.5)
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        ellipse_from_mask(np.zeros((2, 2, 2), bool))
