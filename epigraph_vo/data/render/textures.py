"""World-anchored procedural textures, filtered by the pixel footprint so they do not shimmer.

Two kinds: tileable fractal noise (a periodic FFT synthesis with a mip pyramid, sampled
trilinearly), and box-filtered periodic pulses (window grids, lane dashes, paving joints) whose
coverage over a pixel footprint is computed in closed form.
"""
from __future__ import annotations

import numpy as np

TILE = 512  # texels per side of a noise tile (level 0)
MIP_LEVELS = 7  # 512 .. 8 texels
REMAP_COLUMNS = 4096  # cv2.remap maps must be narrower than 32767 columns


def _spectral_levels(rng: np.random.Generator, beta: float) -> list[np.ndarray]:
    """A periodic noise tile with amplitude ~ 1/f^beta and its band-limited, downsampled mips."""
    spectrum = np.fft.rfft2(rng.standard_normal((TILE, TILE)))
    fy = np.abs(np.fft.fftfreq(TILE))[:, None]
    fx = np.fft.rfftfreq(TILE)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    spectrum *= f ** -beta
    spectrum[0, 0] = 0.0
    levels = []
    for level in range(MIP_LEVELS):
        n = TILE >> level
        # Cropping the spectrum to the level's Nyquist band is an exact, periodic downsampling
        keep_y = np.r_[0:n // 2, TILE - n // 2:TILE]
        tile = np.fft.irfft2(spectrum[keep_y][:, :n // 2 + 1], s=(n, n)) * (n / TILE) ** 2
        levels.append(tile)
    scale = levels[0].std()
    return [np.ascontiguousarray(t / scale, dtype=np.float32) for t in levels]


class NoiseTexture:
    """Zero-mean, unit-variance fractal noise tiling the plane every ``TILE * texel`` metres."""

    def __init__(self, rng: np.random.Generator, texel: float, beta: float = 0.8):
        self.texel = float(texel)
        self.levels = _spectral_levels(rng, beta)

    def sample(self, a: np.ndarray, b: np.ndarray, footprint: np.ndarray) -> np.ndarray:
        """Noise at surface coordinates ``(a, b)`` in metres, each filtered to ``footprint`` metres.

        All inputs have the same shape; so has the result (float32).
        """
        lod = np.clip(np.log2(np.maximum(footprint, 1e-6) / self.texel), 0.0, MIP_LEVELS - 1.001)
        lo = np.floor(lod).astype(np.int32)
        frac = (lod - lo).astype(np.float32)
        out = np.empty(a.shape, dtype=np.float32)
        for level in np.unique(lo):
            sel = lo == level
            v0 = self._bilinear(int(level), a[sel], b[sel])
            v1 = self._bilinear(int(level) + 1, a[sel], b[sel])
            out[sel] = v0 + frac[sel] * (v1 - v0)
        return out

    def _bilinear(self, level: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        import cv2

        tile = self.levels[level]
        n = tile.shape[0]
        scale = 1.0 / (self.texel * (1 << level))
        # Wrap in float64 first: texel coordinates far from the origin lose precision in float32
        x = np.mod(a * scale, n).astype(np.float32).reshape(-1)
        y = np.mod(b * scale, n).astype(np.float32).reshape(-1)
        out = cv2.remap(tile, _as_map(x), _as_map(y), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        return out.reshape(-1)[:len(x)].reshape(a.shape)


def _as_map(values: np.ndarray) -> np.ndarray:
    """``[N]`` -> a ``[rows, <= REMAP_COLUMNS]`` map for cv2.remap, zero-padded at the end."""
    if len(values) <= REMAP_COLUMNS:
        return values.reshape(1, -1)
    rows = -(-len(values) // REMAP_COLUMNS)
    out = np.zeros(rows * REMAP_COLUMNS, dtype=np.float32)
    out[:len(values)] = values
    return out.reshape(rows, REMAP_COLUMNS)


def _pulse_integral(x: np.ndarray, period: float, start: float, stop: float) -> np.ndarray:
    """Integral from 0 to ``x`` of the periodic indicator of ``[start, stop)`` (period ``period``)."""
    n = np.floor(x / period)
    r = x - n * period
    return n * (stop - start) + np.clip(r - start, 0.0, stop - start)


def pulse_coverage(x: np.ndarray, period: float, start: float, stop: float,
                   footprint: np.ndarray) -> np.ndarray:
    """Fraction of the pixel footprint ``[x - w/2, x + w/2]`` inside the periodic ``[start, stop)``.

    The exact box filter of a periodic pulse: sharp up close, the mean duty cycle far away.
    """
    w = np.maximum(footprint, 1e-4)
    hi = _pulse_integral(x + 0.5 * w, period, start, stop)
    lo = _pulse_integral(x - 0.5 * w, period, start, stop)
    return ((hi - lo) / w).astype(np.float32)


def band_coverage(x: np.ndarray, start: float, stop: float, footprint: np.ndarray) -> np.ndarray:
    """Fraction of the footprint around ``x`` inside the single interval ``[start, stop)``."""
    w = np.maximum(footprint, 1e-4)
    lo = np.maximum(x - 0.5 * w, start)
    hi = np.minimum(x + 0.5 * w, stop)
    return (np.clip(hi - lo, 0.0, None) / w).astype(np.float32)
