"""Hole detection in images of a net, from the image alone (OpenCV and NumPy/SciPy).

Method
------
A net is a periodic texture: two families of parallel twines. Where the net is torn
the texture is missing and the water behind shows through, so a hole is a compact
region that (1) has lost the mesh's periodic contrast, (2) is as dark as the water
seen through the mesh cells around it and (3) is surrounded by intact net. All three are
measured relative to the surrounding net, which makes the test independent of range,
lamp fall-off and turbidity:

1. **Lattice and noise.** In tiles the two strongest peaks of the power spectrum are
   the twine families' spatial frequencies k1, k2 (cycles/px). They give the local
   mesh pitch (px) and, since the bar length is known, the local image metric
   G = s^2 (k1 k1^T + k2 k2^T) (m^2/px^2, s the twine spacing in metres, square mesh),
   so sizes come out in metres without knowing the range; perspective is handled
   because G is local. The median of the tiles' high-frequency power is the sensor
   noise (the mesh sits on a few lattice harmonics, the rest of the scene is smooth).
2. **Mesh energy.** A difference-of-Gaussians band-pass tuned to the local pitch, squared
   and smoothed over about one cell, less the band-passed noise, is the local mesh
   contrast E. Its robust reference E_ref is a median over large neighbourhoods (a median
   of tile medians): R = sqrt(E / E_ref) is 1 on intact net and 0 where the twine is gone.
   Where E_ref is not well above the noise's energy in the band, R says nothing.
3. **Water level.** Only the net seen plainly (R about 1, a pitch clear of anything else)
   sets the levels: its mean brightness N (interpolated over the rest by a normalised
   convolution, so it follows the lamp's fall-off) and, in every tile, a low percentile
   of its pixels, the water seen through the cells (W, kept as a ratio to N). A fish is
   darker than the water behind the net and must not pass for it. b = (local mean - W) /
   (N - W) is ~0 for open water, ~1 for net, > 1 for fouling (it fills cells) and < 0
   for fish. Pixels darker than the water by more than a fraction of it are in front of
   the net (a fish hides the backscatter behind it): never part of a hole.
4. **Candidates** are components of R < ``core_ratio``, grown by hysteresis into
   R < ``edge_ratio`` (the half-contrast edge is unbiased for size), after an opening by
   about a pitch that cuts thin bands (a rope, a seam) from what they touch. Each gets its
   size from G, its area in mesh cells, its elongation, its median b and the median R in
   a ring about it.
5. **Distractors** are scored down: a rope is a long narrow band (elongation), fouling
   is bright (b high), a fish is darker than the water (b < 0, its tolerance widening
   with the water level's uncertainty in turbid water), a broken bar merges only two
   cells (too small), the lamp's fall-off into a dark corner has no intact net around
   it. The confidence in [0, 1] is the geometric mean of the margins of the contrast
   loss, size, darkness and shape, times the surround's; the default threshold is 0.5.
   A fish at the distance where its shade matches the water cannot be told from a hole
   in one image; the inspection's merge over frames can (fish move).

Assumptions: a square mesh (bars at +-45 deg from the horizontal, any roll of the image
is tolerated by the lattice estimate; width/height are measured along the image axes),
bar length ``half_mesh_m`` known, the twine brighter or darker than the water but
resolved (a mesh pitch of at least ~2.3 px).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from netpen._extras import deferred_import

# OpenCV (the vision extra) loads at the first detection: the settings and findings above it are
# plain dataclasses that the inspection payload imports on the default install
cv2 = deferred_import("cv2", "hole detection (netpen.vision)", "vision")

NOISE_MIN_FREQ = 0.3  # cycles/px: above this the spectrum's median is the sensor noise
MIN_MESH_SNR = 4.0  # the mesh's band energy over the noise's, for a loss of it to be evidence
# the net seen plainly (R within these): where the water and net levels are measured
PLAIN_RATIO = (0.6, 1.6)
MIN_PLAIN_FRACTION = 0.15  # of a tile, for its water level to count
WATER_PERCENTILE = 5.0  # the water through the cells: this low percentile of the plain net's pixels
OCCLUDER_DARKER = 0.15  # darker than the water by more than this fraction of it: in front of the net
# the water test's tolerance (b units): WATER_TOLERANCE, as a hole's water level is measured (the
# motion blur lifts the cells), plus the water level's uncertainty, WATER_LEVEL_ACCURACY of it
# (the lamp's profile between tiles, the percentile's noise) over the net's contrast: wide in
# turbid water, where the backscatter is many times that contrast; at most WATER_TOLERANCE_MAX
WATER_TOLERANCE = 0.25
WATER_LEVEL_ACCURACY = 0.02
WATER_TOLERANCE_MAX = 1.0
OPEN_PITCHES = 1.0  # the opening that cuts thin bands from holes, in mesh pitches
SURROUND_RATIO = (0.5, 0.8)  # the ring's median R: no confidence at the first, full at the second


@dataclass(frozen=True)
class Finding:
    """One suspected hole.

    ``x_px``, ``y_px``: centre (px, image x right, y down); ``bbox``: (x0, y0, x1, y1) px;
    ``width_m``/``height_m``: extent along the image's x/y on the net (m); ``area_m2``:
    open area (m^2); ``confidence`` in [0, 1].
    """

    x_px: float
    y_px: float
    bbox: tuple[int, int, int, int]
    width_m: float
    height_m: float
    area_m2: float
    confidence: float
    pitch_px: float = math.nan  # local twine spacing (px): how well the mesh was resolved
    elongation: float = math.nan
    brightness: float = math.nan  # b of the module docstring
    surround: float = math.nan  # median mesh contrast ratio R in a ring about it
    mesh_snr: float = math.nan  # the mesh's expected band energy over the noise's, at it


@dataclass(frozen=True)
class DetectorParams:
    """Detector settings; the defaults suit a 2.5 cm bar square mesh seen from 1.5-4 m."""

    half_mesh_m: float = 0.025  # bar length, knot to knot (m)
    threshold: float = 0.5  # findings below this confidence are dropped by ``detect_holes``
    core_ratio: float = 0.3
    edge_ratio: float = 0.5
    min_cells: float = 5.0  # smallest hole, in mesh cells (a broken bar opens 2)
    max_elongation: float = 3.5  # longer over narrower axis: beyond, a rope or seam
    min_pitch_px: float = 2.3
    max_pitch_px: float = 60.0
    tile_px: int = 0  # 0: chosen from the global mesh pitch
    min_snr: float = 6.0  # spectral peak over median power for a tile to count as net
    keep_all: bool = False  # also return findings below the threshold (for PR curves)


# -- lattice -------------------------------------------------------------------------------------


def _to_gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2GRAY) if img.shape[2] >= 3 else img[..., 0]
    img = img.astype(np.float32)
    peak = 255.0 if img.max() <= 255 else float(np.iinfo(np.uint16).max)
    return img / peak


def _peaks(power: np.ndarray, freqs: tuple[np.ndarray, np.ndarray], f_lo: float, f_hi: float):
    """The two strongest non-collinear spectral peaks of every tile.

    power: (n, T, T//2+1) rfft2 power. Returns the flat bin indices of both peaks (n,) and
    the weaker peak's ratio to the median in-band power (n,).
    """
    fy, fx = freqs
    fr = np.hypot(fx, fy)
    band = (fr >= f_lo) & (fr <= f_hi)
    n = power.shape[0]
    P = np.where(band[None], power, 0.0).reshape(n, -1)
    i1 = np.argmax(P, axis=1)
    k1 = np.column_stack([fx.ravel()[i1], fy.ravel()[i1]])  # bin resolution; refined later
    # the second family: at least 35 deg away in direction (either sign of k: the spectrum is real)
    u1 = k1 / np.maximum(np.linalg.norm(k1, axis=1, keepdims=True), 1e-12)
    cosang = np.abs(u1[:, 0:1] * fx.ravel()[None] + u1[:, 1:2] * fy.ravel()[None]) / np.maximum(
        fr.ravel(), 1e-12
    )
    P2 = np.where(cosang < math.cos(math.radians(35.0)), P, 0.0)
    i2 = np.argmax(P2, axis=1)
    inband = power.reshape(n, -1)[:, band.ravel()]
    med = np.median(inband, axis=1)
    snr = np.minimum(P[np.arange(n), i1], P2[np.arange(n), i2]) / np.maximum(med, 1e-20)
    return i1, i2, snr


def _refine(power: np.ndarray, idx: np.ndarray, freqs) -> np.ndarray:
    """Sub-bin peak positions: power-weighted centroid over the 3 x 3 bins about each peak."""
    fy, fx = freqs
    T, Tc = fy.shape
    n = len(idx)
    r, c = np.divmod(idx.astype(int), Tc)
    rows = (r[:, None] + np.array([-1, 0, 1])[None]) % T  # (n, 3)
    cols = np.clip(c[:, None] + np.array([-1, 0, 1])[None], 0, Tc - 1)
    w = power[np.arange(n)[:, None, None], rows[:, :, None], cols[:, None, :]]  # (n, 3, 3)
    w = np.maximum(w - w.min(axis=(1, 2), keepdims=True), 0.0)
    f_x = fx[rows[:, :, None], cols[:, None, :]]
    f_y = fy[rows[:, :, None], cols[:, None, :]]
    tot = np.maximum(w.sum(axis=(1, 2)), 1e-20)
    return np.column_stack([(w * f_x).sum(axis=(1, 2)) / tot, (w * f_y).sum(axis=(1, 2)) / tot])


def mesh_pitch_px(image: np.ndarray) -> float:
    """Twine spacing of the whole image from its power spectrum (the mean of the two families' periods).

    Parameters
    ----------
    image : numpy.ndarray
        Grayscale or BGR image, uint8, uint16 or float, shape (H, W) or (H, W, 3).

    Returns
    -------
    float
        Spacing, px; NaN when no periodic mesh is found.
    """
    g = _to_gray(image)
    H, W = g.shape
    T = int(2 ** math.floor(math.log2(min(H, W, 512))))
    y0, x0 = (H - T) // 2, (W - T) // 2
    tile = g[y0 : y0 + T, x0 : x0 + T]
    tile = tile - cv2.GaussianBlur(tile, (0, 0), 20.0)  # the lamp's fall-off is not the mesh
    k1, k2, snr, _ = _tile_lattice(tile[None], T, 2.0, min(T / 3.0, 40.0))
    if not snr[0] > 4.0:
        return math.nan
    return float(0.5 * (1 / np.linalg.norm(k1[0]) + 1 / np.linalg.norm(k2[0])))


def _tile_lattice(tiles: np.ndarray, T: int, min_pitch: float, max_pitch: float):
    """Both twine families' spatial frequencies (cycles/px, (n, 2) each) and the peaks' SNR (n,) of
    every tile, and its sensor-noise variance (n,; image units squared, :func:`_noise_variance`)."""
    win = np.outer(np.hanning(T), np.hanning(T)).astype(np.float32)
    t = tiles.astype(np.float32) - tiles.mean(axis=(1, 2), keepdims=True, dtype=np.float32)
    F = np.fft.rfft2(t * win[None])
    power = (F.real**2 + F.imag**2).astype(np.float64)
    fy = np.fft.fftfreq(T)[:, None] * np.ones((1, T // 2 + 1))
    fx = np.fft.rfftfreq(T)[None, :] * np.ones((T, 1))
    freqs = (fy, fx)
    i1, i2, snr = _peaks(power, freqs, 1.0 / max_pitch, 1.0 / min_pitch)
    noise_var = _noise_variance(power, freqs, float(np.sum(win.astype(np.float64) ** 2)))
    return _refine(power, i1, freqs), _refine(power, i2, freqs), snr, noise_var


def _noise_variance(power: np.ndarray, freqs, window_energy: float) -> np.ndarray:
    """Sensor-noise variance of every tile from its power spectrum (image units squared).

    White noise spreads evenly over the spectrum while the mesh is concentrated at its lattice's
    harmonics (a few bins) and the scene's other content (lamp fall-off, fish, holes) at low
    frequencies, so the median power over the high frequencies is the noise floor: a windowed
    periodogram of white noise of variance s^2 is exponential with mean s^2 * sum(w^2), whose
    median is ln 2 times that. (A statistic of quiet image blocks would take the blurred twine in
    the cells for noise, two to three times the true noise on a clear net.)
    """
    fy, fx = freqs
    band = (np.hypot(fx, fy) >= NOISE_MIN_FREQ) & (fx > 0)  # fx = 0 holds each bin twice
    med = np.median(power.reshape(power.shape[0], -1)[:, band.ravel()], axis=1)
    return med / (math.log(2.0) * window_energy)


# -- the detector --------------------------------------------------------------------------------


def _grid_field(values: np.ndarray, valid: np.ndarray, size: int) -> np.ndarray:
    """Fill invalid grid cells from valid neighbours and smooth with a median (grid units)."""
    v = values.astype(float).copy()
    if not valid.any():
        return np.full_like(v, np.nan)
    if not valid.all():
        # nearest valid cell
        _, (ii, jj) = ndimage.distance_transform_edt(~valid, return_indices=True)
        v = v[ii, jj]
    return ndimage.median_filter(v, size=size, mode="nearest")


def _upsample(grid: np.ndarray, shape: tuple[int, int], T: int) -> np.ndarray:
    """Bilinear field over the image from values at the centres of non-overlapping T x T tiles."""
    H, W = shape
    ny, nx = grid.shape
    up = cv2.resize(grid.astype(np.float32), (nx * T, ny * T), interpolation=cv2.INTER_LINEAR)
    return cv2.copyMakeBorder(up, 0, H - ny * T, 0, W - nx * T, cv2.BORDER_REPLICATE)


def _disk(diameter_px: float) -> np.ndarray:
    """An elliptic structuring element of about this diameter (odd, at least 3 px)."""
    k = max(3, int(round(diameter_px)) | 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def _smooth_fill(values: np.ndarray, weight: np.ndarray, sigma_px: float) -> np.ndarray:
    """Normalised convolution: the Gaussian-weighted mean of ``values`` where ``weight`` is set,
    everywhere (computed at a quarter of the resolution: the field is smooth at that scale)."""
    H, W = values.shape
    f = 4
    size = (max(W // f, 1), max(H // f, 1))
    w = cv2.resize(weight.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    v = cv2.resize((values * weight).astype(np.float32), size, interpolation=cv2.INTER_AREA)
    s = max(sigma_px / f, 0.5)
    num = cv2.GaussianBlur(v, (0, 0), s, borderType=cv2.BORDER_REFLECT)
    den = cv2.GaussianBlur(w, (0, 0), s, borderType=cv2.BORDER_REFLECT)
    out = np.where(den > 1e-3, num / np.maximum(den, 1e-6), np.nan).astype(np.float32)
    if np.isnan(out).any():  # far from any plain net: the nearest estimate
        bad = np.isnan(out)
        if bad.all():
            out[:] = float(np.mean(values))
        else:
            _, (ii, jj) = ndimage.distance_transform_edt(bad, return_indices=True)
            out = out[ii, jj]
    return cv2.resize(out, (W, H), interpolation=cv2.INTER_LINEAR)


def analyse(image: np.ndarray, params: DetectorParams | None = None) -> dict:
    """The detector's intermediate maps (for debugging and figures) and its findings (all of them).

    Parameters
    ----------
    image : numpy.ndarray
        Grayscale or BGR image, uint8, uint16 or float, shape (H, W) or (H, W, 3).
    params : DetectorParams, optional
        Detector settings; default ``DetectorParams()``.

    Returns
    -------
    dict
        ``findings`` (list of Finding, most confident first, no threshold applied) and
        ``tile_px``; when the mesh was found, also the maps ``R``, ``b``, ``pitch``, ``E_ref``,
        ``W_ref``, ``N_ref``, ``E_noise`` (the noise's energy in the band), ``plain`` (the net
        seen plainly) and ``occluded`` (in front of the net) of the module docstring, and
        ``sigma_n``, the sensor noise (image units, 1 = full scale).
    """
    p = params or DetectorParams()
    g = _to_gray(image)
    H, W = g.shape
    pitch0 = mesh_pitch_px(g)
    if p.tile_px:
        T = p.tile_px
    else:
        want = 10 * (pitch0 if math.isfinite(pitch0) else 6.0)
        T = int(min(max(2 ** math.ceil(math.log2(want)), 64), 512))
    T = min(T, int(2 ** math.floor(math.log2(min(H, W)))))
    ny, nx = H // T, W // T
    tiles = g[: ny * T, : nx * T].reshape(ny, T, nx, T).swapaxes(1, 2).reshape(-1, T, T)
    k1, k2, snr, noise_var = _tile_lattice(tiles, T, p.min_pitch_px * 0.9, min(p.max_pitch_px, T / 3.0))
    pitch_t = 0.5 * (
        1 / np.maximum(np.linalg.norm(k1, axis=1), 1e-6) + 1 / np.maximum(np.linalg.norm(k2, axis=1), 1e-6)
    )
    valid = (snr >= p.min_snr) & (pitch_t >= p.min_pitch_px)
    valid_g = valid.reshape(ny, nx)
    result = {"findings": [], "tile_px": T}
    if valid.sum() < 3:
        return result
    # local metric G (m^2/px^2) from the lattice: twine spacing s_m for a square mesh = bar length
    s_m = p.half_mesh_m
    G = s_m**2 * (k1[:, :, None] * k1[:, None, :] + k2[:, :, None] * k2[:, None, :])
    med = 3
    G_grid = [_grid_field(G[:, i, j].reshape(ny, nx), valid_g, med) for i, j in ((0, 0), (0, 1), (1, 1))]
    pitch_grid = _grid_field(pitch_t.reshape(ny, nx), valid_g, med)
    pitch = _upsample(pitch_grid, (H, W), T)

    # mesh energy at a few scales, each pixel taking the scale of its pitch (log-interpolated)
    sigma_n = math.sqrt(float(np.median(noise_var)))  # sensor noise (image units)
    lo, hi = float(np.nanmin(pitch_grid)), float(np.nanmax(pitch_grid))
    scales = np.exp(np.arange(math.log(lo), math.log(hi) + 0.35, 0.35))
    # each pixel's scale index, fractional: its energy and mean interpolate linearly between the
    # two nearest scales (triangular weights; a scale no pixel uses is not computed)
    li = np.clip((np.log(pitch) - math.log(scales[0])) / 0.35, 0, len(scales) - 1).astype(np.float32)
    E = np.zeros((H, W), np.float32)
    E_noise = np.zeros((H, W), np.float32)  # the noise's energy in the same band
    Mn = np.zeros((H, W), np.float32)
    for j, s in enumerate(scales):
        wj = np.maximum(0.0, 1.0 - np.abs(li - j))
        if not wj.any():
            continue
        s1, s2 = 0.153 * s, 0.306 * s  # the DoG's pass band peaks at 1 / s
        bp = cv2.GaussianBlur(g, (0, 0), max(s1, 0.3)) - cv2.GaussianBlur(g, (0, 0), s2)
        # the same band-pass of white noise, to subtract its energy
        delta = np.zeros((int(8 * s2) * 2 + 1,) * 2, np.float32)
        delta[delta.shape[0] // 2, delta.shape[1] // 2] = 1.0
        kern = cv2.GaussianBlur(delta, (0, 0), max(s1, 0.3)) - cv2.GaussianBlur(delta, (0, 0), s2)
        e_noise = (sigma_n**2) * float(np.sum(kern**2))
        E += wj * np.maximum(cv2.GaussianBlur(bp * bp, (0, 0), 0.55 * s) - e_noise, 0.0)
        E_noise += wj * e_noise
        Mn += wj * cv2.GaussianBlur(g, (0, 0), 0.55 * s)

    def tiles_of(img):
        return img[: ny * T, : nx * T].reshape(ny, T, nx, T).swapaxes(1, 2).reshape(ny, nx, -1)

    big = max(3, int(round(3 * 64 / T)) | 1)
    # the mesh contrast against its median over large neighbourhoods (a median of tile medians:
    # robust to a hole or fish covering part of them)
    E_ref = _upsample(_grid_field(np.median(tiles_of(E), axis=2), valid_g, big), (H, W), T)
    R = np.sqrt(E / np.maximum(E_ref, 1e-12))
    pitch_med = float(np.nanmedian(pitch_grid))
    # the net seen plainly: the usual mesh contrast (not a hole, a fish, fouling, nor the strong
    # edge of one), a pitch clear of anything else. Only these pixels set the water and net levels:
    # a fish is darker than the water behind the net and must not pass for it
    plain = ((PLAIN_RATIO[0] < R) & (PLAIN_RATIO[1] > R)).astype(np.uint8)
    plain = cv2.erode(plain, _disk(2 * pitch_med + 1)).astype(bool)
    plain_t = tiles_of(plain)
    n_plain = plain_t.sum(axis=2)
    ok_t = valid_g & (n_plain >= MIN_PLAIN_FRACTION * T * T)
    if not ok_t.any():  # the net nowhere seen plainly: no water or net level to compare with
        return result
    # the net's mean brightness, interpolated over what is not plain net by a normalised
    # convolution (it follows the lamp's fall-off; a median over tiles would flatten its peak)
    N_ref = _smooth_fill(Mn, plain, 0.5 * T)
    # water through the cells: a low percentile of the plain net's pixels, less the noise's share of
    # it, as a ratio to the net's brightness (both scale with the lamp, so the ratio is flat and its
    # median over large neighbourhoods is not biased by the beam's profile)
    g_t = np.sort(np.where(plain_t, tiles_of(g), np.inf), axis=2)
    k_t = np.clip((WATER_PERCENTILE / 100.0 * n_plain).astype(int), 0, T * T - 1)
    W_t = np.take_along_axis(g_t, k_t[..., None], axis=2)[..., 0] + 1.645 * sigma_n
    N_t = np.where(ok_t, (tiles_of(Mn) * plain_t).sum(axis=2) / np.maximum(n_plain, 1), 1.0)
    W_ref = N_ref * _upsample(_grid_field(np.where(ok_t, W_t / N_t, 0.0), ok_t, big), (H, W), T)
    contrast = np.maximum(N_ref - W_ref, 1e-6)  # the net's brightness over the water's
    b = (Mn - W_ref) / contrast
    # in front of the net: darker than the water seen through it (nothing on the net's plane is;
    # a fish hides the backscatter behind it), and by more than twice the noise (with little
    # backscatter the water itself is dark); never part of a hole
    occluded = Mn < (1.0 - OCCLUDER_DARKER) * W_ref - 2.0 * sigma_n
    # and its rim, where the smoothing blends it with the net (about a pitch)
    occluded = cv2.dilate(occluded.astype(np.uint8), _disk(2 * pitch_med + 1)).astype(bool)
    # where the net is not resolved, or its mesh not seen above the noise (turbid water, the lamp's
    # fall-off at the corners), a lost contrast is no evidence: say nothing
    usable = (pitch >= p.min_pitch_px) & (E_ref >= MIN_MESH_SNR * E_noise) & (E_ref > 0)
    # the filters see a mirrored image at the border: no hole cores in a margin of ~2 pitches
    margin = np.zeros((H, W), bool)
    mg = int(math.ceil(2.0 * pitch_med)) + 4
    margin[mg:-mg, mg:-mg] = True
    # an opening by about a pitch cuts thin bands of lost contrast (a rope, a seam, a fish's rim)
    # from what they touch: a hole of the smallest size is several pitches across
    edge = ((p.edge_ratio > R) & usable & ~occluded).astype(np.uint8)
    edge = cv2.morphologyEx(edge, cv2.MORPH_OPEN, _disk(OPEN_PITCHES * pitch_med)).astype(bool)
    core = (p.core_ratio > R) & edge & margin
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(edge.astype(np.uint8), connectivity=8)
    has_core = np.zeros(n_lab, bool)
    has_core[np.unique(labels[core])] = True
    result.update(
        R=R,
        b=b,
        pitch=pitch,
        E_ref=E_ref,
        W_ref=W_ref,
        N_ref=N_ref,
        plain=plain,
        occluded=occluded,
        E_noise=E_noise,
        sigma_n=sigma_n,
    )
    findings = []
    cell_m2 = p.half_mesh_m**2
    for lab in range(1, n_lab):
        if not has_core[lab]:
            continue
        x0, y0, bw, bh, area_px = stats[lab]
        if area_px < 4:
            continue
        sl = (slice(y0, y0 + bh), slice(x0, x0 + bw))
        m = labels[sl] == lab
        yy, xx = np.nonzero(m)
        cx, cy = float(xx.mean() + x0), float(yy.mean() + y0)
        gy_, gx_ = (cy - T / 2) / T, (cx - T / 2) / T
        gy_ = min(max(gy_, 0), ny - 1)
        gx_ = min(max(gx_, 0), nx - 1)
        Gxx, Gxy, Gyy = (
            float(ndimage.map_coordinates(q, [[gy_], [gx_]], order=1, mode="nearest")[0]) for q in G_grid
        )
        det = max(Gxx * Gyy - Gxy * Gxy, 1e-20)
        # the half-contrast edge lies about one pitch inside the opening on each side (the
        # band-pass and the energy window reach that far across it): add it back
        pc = float(pitch[int(cy), int(cx)])
        bw_px, bh_px = xx.max() - xx.min() + 1 + 2 * pc, yy.max() - yy.min() + 1 + 2 * pc
        width_m = bw_px * math.sqrt(Gxx)
        height_m = bh_px * math.sqrt(Gyy)
        fill = float(area_px) / ((xx.max() - xx.min() + 1) * (yy.max() - yy.min() + 1))
        area_m2 = fill * bw_px * bh_px * math.sqrt(det)
        # elongation in metric coordinates (second moments through G)
        Gm = np.array([[Gxx, Gxy], [Gxy, Gyy]])
        C = np.cov(np.vstack([xx, yy])) if len(xx) > 2 else np.eye(2)
        ev = np.linalg.eigvals(Gm @ C).real
        elong = math.sqrt(max(ev.max(), 1e-12) / max(ev.min(), 1e-12))
        cells = area_m2 / cell_m2
        r_min = float(np.percentile(R[sl][m], 5))
        # the ring about it, out to two pitches: intact mesh around an opening
        rg = int(math.ceil(2 * pc))
        ry0, ry1, rx0, rx1 = max(y0 - rg, 0), min(y0 + bh + rg, H), max(x0 - rg, 0), min(x0 + bw + rg, W)
        inner = (labels[ry0:ry1, rx0:rx1] == lab).astype(np.uint8)
        ring = cv2.dilate(inner, _disk(2 * rg + 1)).astype(bool) & ~inner.astype(bool)
        surround = float(np.median(R[ry0:ry1, rx0:rx1][ring])) if ring.any() else math.nan
        mesh_snr = float(np.median((E_ref[sl] / np.maximum(E_noise[sl], 1e-20))[m]))
        bright = float(np.median(b[sl][m]))
        w_over_c = float(np.median(W_ref[sl][m] / contrast[sl][m]))
        water_tol = min(WATER_TOLERANCE + WATER_LEVEL_ACCURACY * w_over_c, WATER_TOLERANCE_MAX)
        # margins, each in [0, 1]
        s_contrast = float(np.clip((p.edge_ratio - r_min) / (p.edge_ratio - 0.15), 0.0, 1.0))
        s_size = float(np.clip(math.log(max(cells, 1e-9) / p.min_cells) / math.log(3.0) + 0.5, 0.0, 1.0))
        # open water through a hole reads b ~ 0: fouling is brighter, a fish at the net darker
        s_dark = float(np.clip(2.0 - abs(bright) / water_tol, 0.0, 1.0))
        s_shape = float(np.clip((p.max_elongation - elong) / (p.max_elongation - 2.0), 0.0, 1.0))
        # an opening in an intact net: the mesh seen as usual around it (not the fall-off of the
        # contrast toward a dark corner, nor noise where the mesh is barely seen)
        r_lo, r_hi = SURROUND_RATIO
        s_surround = (
            float(np.clip((surround - r_lo) / (r_hi - r_lo), 0.0, 1.0)) if math.isfinite(surround) else 0.0
        )
        # the margins' geometric mean: how much it looks like a hole; times whether it is one in a
        # net seen well around it
        conf = float((s_contrast * s_size * s_dark * s_shape) ** 0.25 * s_surround)
        findings.append(
            Finding(
                cx,
                cy,
                (int(x0), int(y0), int(x0 + bw), int(y0 + bh)),
                float(width_m),
                float(height_m),
                area_m2,
                conf,
                float(pitch[int(cy), int(cx)]),
                elong,
                bright,
                surround,
                mesh_snr,
            )
        )
    findings.sort(key=lambda f: -f.confidence)
    result["findings"] = findings
    return result


def detect_holes(image: np.ndarray, params: DetectorParams | None = None) -> list[Finding]:
    """Holes in one image, most confident first.

    Findings below ``params.threshold`` are dropped unless ``params.keep_all``.

    Parameters
    ----------
    image : numpy.ndarray
        Grayscale or BGR image, uint8, uint16 or float, shape (H, W) or (H, W, 3).
    params : DetectorParams, optional
        Detector settings; default ``DetectorParams()``.

    Returns
    -------
    list of Finding
        The suspected holes.
    """
    p = params or DetectorParams()
    found = analyse(image, p)["findings"]
    return found if p.keep_all else [f for f in found if f.confidence >= p.threshold]


def annotate(image: np.ndarray, findings: list[Finding]) -> np.ndarray:
    """A BGR copy of the image with a box and a label (size, confidence) per finding.

    Parameters
    ----------
    image : numpy.ndarray
        Grayscale or BGR image (normalised to uint8 if it is not).
    findings : list of Finding
        What to draw (red at confidence >= 0.5, orange below).

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The annotated image.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img[..., :3].copy()
    for f in findings:
        x0, y0, x1, y1 = f.bbox
        color = (0, 0, 255) if f.confidence >= 0.5 else (0, 200, 255)
        cv2.rectangle(out, (x0, y0), (x1, y1), color, 2)
        label = f"{100 * f.width_m:.0f}x{100 * f.height_m:.0f} cm  {f.confidence:.2f}"
        cv2.putText(out, label, (x0, max(y0 - 5, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)
    return out


def detect_images(paths, out_dir, params: DetectorParams | None = None) -> list[tuple[str, Finding]]:
    """Run the detector on image files; write annotated PNGs and ``findings.csv`` to ``out_dir``.

    Parameters
    ----------
    paths : iterable of path-like
        Any image OpenCV reads (colour or grayscale, 8 or 16 bit).
    out_dir : path-like
        Created if missing. Gets ``<stem>_holes.png`` per image and ``findings.csv`` with
        columns image, x_px, y_px, width_m, height_m, confidence.
    params : DetectorParams, optional
        Detector settings; default ``DetectorParams()``.

    Returns
    -------
    list of tuple of (str, Finding)
        Image path and finding, for every finding above the threshold.

    Raises
    ------
    ValueError
        For an image OpenCV cannot read.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for path in paths:
        path = Path(path)
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"cannot read image {path}")
        found = detect_holes(img, params)
        cv2.imwrite(str(out / f"{path.stem}_holes.png"), annotate(img, found))
        rows.extend((str(path), f) for f in found)
    with open(out / "findings.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["image", "x_px", "y_px", "width_m", "height_m", "confidence"])
        for name, f in rows:
            w.writerow(
                [
                    name,
                    f"{f.x_px:.1f}",
                    f"{f.y_px:.1f}",
                    f"{f.width_m:.3f}",
                    f"{f.height_m:.3f}",
                    f"{f.confidence:.3f}",
                ]
            )
    return rows
