"""Image codecs of the camera streams: JPEG (color) and 16-bit PNG (depth, lossless).

Color frames travel as baseline JPEG with 4:2:0 chroma subsampling (the
subsampling the recorder's yuv420p video keeps anyway), through
libjpeg-turbo (simplejpeg).  Depth frames (uint16, device units) travel as
16-bit grayscale PNG: lossless, readable by any image tool.  The PNG writer
here uses the "Sub" filter on every row (vectorised with numpy) and zlib;
the reader accepts any filter type, so PNGs from other tools decode too.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from .errors import MessageError

COLOR_ENCODINGS = ("jpeg",)
DEPTH_ENCODINGS = ("png16",)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _simplejpeg():
    try:
        import simplejpeg
    except ImportError as exc:  # a base dependency; only a broken install lands here
        raise ImportError("JPEG needs the `simplejpeg` module: pip install simplejpeg") from exc
    return simplejpeg


def encode_jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    """JPEG of an HxWx3 uint8 RGB image, 4:2:0 subsampled."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"color image must be HxWx3 uint8, got {rgb.shape} {rgb.dtype}")
    return _simplejpeg().encode_jpeg(np.ascontiguousarray(rgb), quality=int(quality), colorspace="RGB",
                                     colorsubsampling="420", fastdct=True)


def jpeg_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a JPEG header; MessageError if the bytes are not a JPEG."""
    try:
        height, width, _, _ = _simplejpeg().decode_jpeg_header(data)
    except ValueError as exc:
        raise MessageError("bad_image", f"not a JPEG: {exc}") from exc
    return int(width), int(height)


def decode_jpeg(data: bytes) -> np.ndarray:
    """HxWx3 uint8 RGB from JPEG bytes; MessageError on corrupt data."""
    try:
        return _simplejpeg().decode_jpeg(data, colorspace="RGB", fastdct=True, fastupsample=True)
    except ValueError as exc:
        raise MessageError("bad_image", f"JPEG does not decode: {exc}") from exc


# 16-bit PNG -----------------------------------------------------------------
def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def encode_png16(depth: np.ndarray, level: int = 1) -> bytes:
    """Lossless 16-bit grayscale PNG of an HxW uint16 image (zlib level 1: fast, about 2-3x smaller)."""
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise ValueError(f"depth image must be HxW uint16, got {depth.shape} {depth.dtype}")
    h, w = depth.shape
    raw = depth.astype(">u2").view(np.uint8).reshape(h, w * 2)
    sub = raw.copy()
    sub[:, 2:] -= raw[:, :-2]                  # filter 1 (Sub): byte minus the byte one pixel left, mod 256
    rows = np.empty((h, w * 2 + 1), np.uint8)
    rows[:, 0] = 1
    rows[:, 1:] = sub
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return PNG_SIGNATURE + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + \
        _chunk(b"IEND", b"")


def _paeth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    p = a.astype(np.int16) + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c)).astype(np.uint8)


def decode_png16(data: bytes) -> np.ndarray:
    """HxW uint16 from a 16-bit grayscale PNG; MessageError if it is anything else or corrupt."""
    if not data.startswith(PNG_SIGNATURE):
        raise MessageError("bad_image", "not a PNG")
    pos, idat, header = len(PNG_SIGNATURE), [], None
    try:
        while pos < len(data):
            (length,) = struct.unpack_from(">I", data, pos)
            kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
            pos += 12 + length
            if kind == b"IHDR":
                header = struct.unpack(">IIBBBBB", body)
            elif kind == b"IDAT":
                idat.append(body)
            elif kind == b"IEND":
                break
        if header is None:
            raise MessageError("bad_image", "PNG without IHDR")
        w, h, bits, color, _, _, interlace = header
        if bits != 16 or color != 0 or interlace != 0:
            raise MessageError("bad_image", f"PNG is not 16-bit grayscale non-interlaced (bits {bits}, color {color})")
        raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8)
    except (struct.error, zlib.error) as exc:
        raise MessageError("bad_image", f"PNG does not decode: {exc}") from exc
    stride = w * 2
    if raw.size != h * (stride + 1):
        raise MessageError("bad_image", f"PNG holds {raw.size} bytes, {h * (stride + 1)} expected")
    rows = raw.reshape(h, stride + 1)
    if np.all(rows[:, 0] == 1):                 # our own writer: every row Sub, all rows at once
        out = np.empty((h, stride), np.uint8)
        for lane in (0, 1):
            out[:, lane::2] = np.cumsum(rows[:, 1 + lane::2], axis=1, dtype=np.uint64).astype(np.uint8)
        return out.view(">u2").reshape(h, w).astype(np.uint16)
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.uint8)
    for i in range(h):
        f, line = rows[i, 0], rows[i, 1:]
        if f == 0:
            cur = line.copy()
        elif f == 1:
            # Sub: a running sum per byte lane (high, low) recovers the row
            cur = np.empty(stride, np.uint8)
            for lane in (0, 1):
                cur[lane::2] = np.cumsum(line[lane::2], dtype=np.uint64).astype(np.uint8)
        elif f == 2:
            cur = line + prev
        elif f in (3, 4):
            cur = line.copy()
            for x in range(stride):  # rare in practice (our writer never uses them): plain loop
                a = int(cur[x - 2]) if x >= 2 else 0
                c = int(prev[x - 2]) if x >= 2 else 0
                pred = (a + int(prev[x])) // 2 if f == 3 else int(_paeth(np.uint8(a), prev[x], np.uint8(c)))
                cur[x] = (int(line[x]) + pred) & 0xFF
        else:
            raise MessageError("bad_image", f"PNG row filter {f} is not defined")
        out[i] = cur
        prev = cur
    return out.view(">u2").reshape(h, w).astype(np.uint16)
