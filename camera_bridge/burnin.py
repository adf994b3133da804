"""A machine-readable stamp in the pixels: frame index and capture time as big binary blocks.

The emulated camera burns a 32 x 4 grid of black / white squares into the
top of every frame: 32 bits of frame index, 64 bits of capture time (ns,
wall clock) and a CRC-32 of those 12 bytes.  Each square is width/32 pixels
wide, grey-level only, so it survives JPEG, 4:2:0 chroma subsampling and
H.264 at ordinary quality; `read_stamp` samples the middle of each square
and checks the CRC, so a misread is reported (None), never a wrong index.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

COLS, ROWS = 32, 4
BITS = COLS * ROWS          # 128 = 32 index + 64 time + 32 crc
BLACK, WHITE = 16, 235      # video-legal luma levels


@dataclass(frozen=True)
class Stamp:
    index: int
    t_ns: int


def block_size(width: int, height: int) -> int:
    """Edge of one square in pixels (the strip is ROWS squares tall)."""
    size = width // COLS
    if size < 3 or size * ROWS > height:
        raise ValueError(f"image {width}x{height} is too small for a {COLS}x{ROWS} stamp")
    return size


def stamp_height(width: int, height: int) -> int:
    """Rows of pixels the stamp covers at the top of the image."""
    return block_size(width, height) * ROWS


def _bits(index: int, t_ns: int) -> np.ndarray:
    body = struct.pack(">IQ", index & 0xFFFFFFFF, t_ns & 0xFFFFFFFFFFFFFFFF)
    word = body + struct.pack(">I", zlib.crc32(body))
    return np.unpackbits(np.frombuffer(word, np.uint8))


def burn_stamp(image: np.ndarray, index: int, t_ns: int) -> None:
    """Write the stamp into an HxWx3 (or HxW) uint8 image in place."""
    h, w = image.shape[:2]
    s = block_size(w, h)
    levels = np.where(_bits(index, t_ns).reshape(ROWS, COLS) == 1, WHITE, BLACK).astype(np.uint8)
    strip = np.repeat(np.repeat(levels, s, axis=0), s, axis=1)
    if image.ndim == 3:
        image[:ROWS * s, :COLS * s] = strip[..., None]
    else:
        image[:ROWS * s, :COLS * s] = strip


def read_stamp(image: np.ndarray) -> Stamp | None:
    """The stamp of a decoded frame (RGB, or a luma plane), or None if it does not check."""
    h, w = image.shape[:2]
    s = block_size(w, h)
    strip = image[:ROWS * s, :COLS * s]
    luma = strip.mean(axis=2) if strip.ndim == 3 else strip.astype(np.float32)
    q = max(1, s // 4)
    cells = luma.reshape(ROWS, s, COLS, s)[:, q:s - q, :, q:s - q]
    bits = (cells.mean(axis=(1, 3)) > (BLACK + WHITE) / 2).astype(np.uint8).ravel()
    word = np.packbits(bits).tobytes()
    body, (crc,) = word[:12], struct.unpack(">I", word[12:])
    if zlib.crc32(body) != crc:
        return None
    index, t_ns = struct.unpack(">IQ", body)
    return Stamp(index, t_ns)
