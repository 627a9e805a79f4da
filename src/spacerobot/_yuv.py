"""RGB(A) frames to planar YUV 4:2:0 (``yuv420p``), compiled, for the MP4 writer of :mod:`spacerobot.animation`.

H.264 in browsers needs 4:2:0. ffmpeg's own RGBA -> yuv420p conversion (swscale) cost about 2 s of CPU for a
30 s clip at 30 fps (640 x 560), a fifth of the whole encode, and the pipe carried 4 bytes a pixel instead of 1.5.
This loop takes about 1 ms a frame (0.9 s a clip), in the drawing process; ffmpeg then only encodes.

The conversion is the one swscale applies by default, so the clip decodes to the same colours as before:
ITU-R BT.601, limited range (Y in [16, 235], Cb/Cr in [16, 240]) with

    Y  = 16  + 219 (0.299 R + 0.587 G + 0.114 B) / 255
    Cb = 128 + 224 (B - Y') / (1.772 * 255),   Cr = 128 + 224 (R - Y') / (1.402 * 255)

(``Y' = 0.299 R + 0.587 G + 0.114 B``), each chroma sample from the mean R, G, B of its 2 x 2 block. The alpha
channel is ignored (the figure is opaque). Width and height must be even (libx264's 4:2:0 needs that anyway).
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel

_KR, _KB = 0.299, 0.114
_KG = 1.0 - _KR - _KB
_YS = 219.0 / 255.0  # luma scale (limited range)
_CB = 224.0 / (255.0 * 2.0 * (1.0 - _KB))  # chroma scales
_CR = 224.0 / (255.0 * 2.0 * (1.0 - _KR))
# fixed point: luma in 1/2^16, chroma (from the sum of a 2 x 2 block) in 1/2^18; rounding by the half offsets
# (np.int32 constants: with Python ints the loops run in int64 and do not vectorise, 6x slower)
_Y_R, _Y_G, _Y_B = (np.int32(round(65536 * _YS * k)) for k in (_KR, _KG, _KB))
_Y_OFF = np.int32(16 * 65536 + 32768)
_CB_R, _CB_G, _CB_B = (np.int32(round(65536 * _CB * k)) for k in (-_KR, -_KG, 1.0 - _KB))
_CR_R, _CR_G, _CR_B = (np.int32(round(65536 * _CR * k)) for k in (1.0 - _KR, -_KG, -_KB))
_C_OFF = np.int32(128 * 262144 + 131072)
_M8, _M24 = np.int32(255), np.uint32(0xFFFFFF)
_S8, _S16, _S18 = np.int32(8), np.int32(16), np.int32(18)


@kernel
def _convert(px: np.ndarray, H: int, W: int, out: np.ndarray) -> None:
    """``px (H * W) uint32``: the RGBA pixels (R in the low byte, little-endian) -> ``out``."""
    for k in range(H * W):
        p = np.int32(px[k] & _M24)
        r = p & _M8
        g = (p >> _S8) & _M8
        b = p >> _S16
        out[k] = np.uint8((_Y_R * r + _Y_G * g + _Y_B * b + _Y_OFF) >> _S16)
    w2 = W // 2
    o_cb = H * W
    o_cr = o_cb + (H // 2) * w2
    rs = np.empty(W, np.int32)  # a row pair's vertical sums, then summed in horizontal pairs (vectorises)
    gs = np.empty(W, np.int32)
    bs = np.empty(W, np.int32)
    for i2 in range(H // 2):
        top = 2 * i2 * W
        for j in range(W):
            a = np.int32(px[top + j] & _M24)
            d = np.int32(px[top + W + j] & _M24)
            rs[j] = (a & _M8) + (d & _M8)
            gs[j] = ((a >> _S8) & _M8) + ((d >> _S8) & _M8)
            bs[j] = (a >> _S16) + (d >> _S16)
        c = i2 * w2
        for j2 in range(w2):
            r = rs[2 * j2] + rs[2 * j2 + 1]
            g = gs[2 * j2] + gs[2 * j2 + 1]
            b = bs[2 * j2] + bs[2 * j2 + 1]
            out[o_cb + c + j2] = np.uint8((_CB_R * r + _CB_G * g + _CB_B * b + _C_OFF) >> _S18)
            out[o_cr + c + j2] = np.uint8((_CR_R * r + _CR_G * g + _CR_B * b + _C_OFF) >> _S18)


def rgba_to_yuv420p(frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``frame (H, W, 4) uint8`` RGBA (C-contiguous, H and W even) -> ``(H * W * 3 // 2) uint8``: the Y plane,
    then Cb, then Cr (into ``out`` if given)."""
    H, W = frame.shape[0], frame.shape[1]
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 4 or H % 2 or W % 2:
        raise ValueError(f"need an (H, W, 4) uint8 frame with H and W even, got {frame.shape} {frame.dtype}")
    if out is None:
        out = np.empty(H * W * 3 // 2, dtype=np.uint8)
    px = np.ascontiguousarray(frame).view("<u4").reshape(H * W)
    _convert(px, H, W, out)
    return out
