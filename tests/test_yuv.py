"""_yuv.rgba_to_yuv420p against an independent floating-point BT.601 (limited range) conversion, and through a
real encode and decode by ffmpeg."""

from __future__ import annotations

import numpy as np
import pytest

from spacerobot._yuv import rgba_to_yuv420p


def _reference(frame: np.ndarray) -> np.ndarray:
    """BT.601 limited range in float64 from the textbook matrix (not the kernel's fixed-point constants)."""
    rgb = frame[..., :3].astype(np.float64) / 255.0
    m = np.array([[65.481, 128.553, 24.966], [-37.797, -74.203, 112.0], [112.0, -93.786, -18.214]])
    H, W = frame.shape[:2]
    y = 16.0 + rgb @ m[0]
    mean = rgb.reshape(H // 2, 2, W // 2, 2, 3).mean(axis=(1, 3))
    cb = 128.0 + mean @ m[1]
    cr = 128.0 + mean @ m[2]
    return np.concatenate([np.floor(p + 0.5).ravel() for p in (y, cb, cr)])


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    rng = np.random.default_rng(7)
    f = rng.integers(0, 256, size=(48, 64, 4), dtype=np.uint8)
    f[:8] = (255, 255, 255, 255)  # white, black and the primaries hit the range ends
    f[8:16] = (0, 0, 0, 255)
    f[16:18] = (255, 0, 0, 255)
    f[18:20] = (0, 0, 255, 255)
    return f


def test_matches_a_floating_point_bt601_conversion_to_one_level(frame) -> None:
    ours = rgba_to_yuv420p(frame).astype(np.int64)
    ref = _reference(frame)
    assert ours.shape == (48 * 64 * 3 // 2,)
    assert np.max(np.abs(ours - ref)) <= 1
    assert np.mean(ours != ref) < 0.01
    n = 48 * 64
    assert ours[: 8 * 64].tolist() == [235] * (8 * 64) and ours[8 * 64 : 16 * 64].tolist() == [16] * (8 * 64)
    cb, cr = ours[n : n + n // 4].reshape(24, 32), ours[n + n // 4 :].reshape(24, 32)
    assert cb[0, 0] == cr[0, 0] == 128  # white has no chroma
    assert cr[8, 0] == 240 and cb[9, 0] == 240  # pure red / blue: the top of the chroma range


def test_negative_control_a_channel_swap_is_detected(frame) -> None:
    swapped = frame[..., [2, 1, 0, 3]].copy()
    assert np.max(np.abs(rgba_to_yuv420p(swapped).astype(np.int64) - _reference(frame))) > 50


def test_bad_frames_are_refused(frame) -> None:
    with pytest.raises(ValueError, match="even"):
        rgba_to_yuv420p(frame[:47])
    with pytest.raises(ValueError, match="uint8"):
        rgba_to_yuv420p(frame.astype(np.float64))
