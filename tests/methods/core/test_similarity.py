"""Schwartz scores, peaks and phase correlation against planted truth (thesis eq. 4.11)."""

import numpy as np
import pytest

from groundmap.datasets import UserError
from groundmap.methods.core._features import i20_ratio, log_enhance
from groundmap.methods.core._peaks import Peak, find_peak
from groundmap.methods.core._scores import (
    box_energies,
    correlate,
    energy_integral,
    fft_shape,
    inverse_norms,
    phase_correlation_surface,
    schwartz_scores,
    spectrum,
    window_energy,
)
from support.textures import smooth_noise

CROPS = [(60, 120), (120, 160), (200, 300)]


def _fourier_shift(image, dx, dy):
    """``image`` moved by (dx, dy) px: out(x, y) = image(x − dx, y − dy), periodic."""
    ky = np.fft.fftfreq(image.shape[0])[:, None]
    kx = np.fft.fftfreq(image.shape[1])[None, :]
    out = np.fft.ifft2(np.fft.fft2(image) * np.exp(-2j * np.pi * (kx * dx + ky * dy)))
    return out.astype(np.complex64) if np.iscomplexobj(image) else out.real.astype(np.float32)


def _brute_force(image, template):
    h, w = template.shape
    out = np.zeros((image.shape[0] - h + 1, image.shape[1] - w + 1))
    t_norm = np.sqrt(np.vdot(template, template).real)
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            window = image[r:r + h, c:c + w]
            norm = t_norm * np.sqrt(np.vdot(window, window).real)
            out[r, c] = abs(np.vdot(template, window)) / norm if norm > 0 else 0.0
    return out


# --- schwartz_scores ------------------------------------------------------------------------------

@pytest.mark.parametrize("complex_", [False, True])
def test_schwartz_scores_equal_brute_force(complex_):
    image = smooth_noise((30, 41), 1, complex_=complex_, sigma=1.0)
    image[:12, :15] = 0                     # some windows without any energy
    template = smooth_noise((7, 9), 2, complex_=complex_, sigma=1.0)
    scores = schwartz_scores(image, template)
    assert scores.dtype == np.float32 and scores.shape == (24, 33)
    np.testing.assert_allclose(scores, _brute_force(image, template), atol=1e-4)


def test_complex_conjugate_sits_on_the_template_side():
    image = smooth_noise((20, 24), 3, complex_=True)
    template = image[5:12, 6:15].copy()
    # a conjugated template is a different pattern: it must not score 1 at the true place
    assert schwartz_scores(image, template)[5, 6] == pytest.approx(1.0, abs=1e-5)
    assert schwartz_scores(image, np.conj(template))[5, 6] < 0.9


@pytest.mark.parametrize("c", [1.0, -2.5, 0.3 + 0.4j, -3j, 1e3 * (1 - 1j)])
def test_score_is_one_when_window_is_a_multiple_of_the_template(c):
    image = smooth_noise((50, 60), 4, complex_=True)
    scores = schwartz_scores(image, c * image[10:30, 20:45])
    assert scores[10, 20] == pytest.approx(1.0, abs=1e-5)
    assert scores.max() <= 1.0


def test_zero_energy_windows_and_zero_template_score_zero_not_nan():
    image = smooth_noise((60, 70), 5)
    image[:, :40] = 0.0
    scores = schwartz_scores(image, smooth_noise((10, 12), 6))
    assert np.isfinite(scores).all()
    assert (scores[:, :40 - 12 + 1] == 0).all()     # windows wholly in the empty half
    assert scores[:, 40:].min() > 0
    zero = schwartz_scores(image, np.zeros((10, 12), np.float32))
    assert np.isfinite(zero).all() and (zero == 0).all()


@pytest.mark.parametrize("size", CROPS)
@pytest.mark.parametrize("complex_", [False, True])
@pytest.mark.parametrize("shift", [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.5), (0.25, 0.75)])
def test_planted_crop_is_recovered(size, complex_, shift):
    image = smooth_noise((320, 420), 7, complex_=complex_)
    dx, dy = shift
    y0, x0 = 57, 83
    template = _fourier_shift(image, dx, dy)[y0:y0 + size[0], x0:x0 + size[1]]
    peak = find_peak(schwartz_scores(image, template))
    # the crop of the moved texture at (x0, y0) is the original at (x0 − dx, y0 − dy)
    assert peak.x == pytest.approx(x0 - dx, abs=0.1)
    assert peak.y == pytest.approx(y0 - dy, abs=0.1)
    assert peak.score > 0.95          # a half-pixel shift of a smooth texture loses a little
    assert peak.second < 0.9


def test_features_of_a_separately_filtered_crop_are_located():
    """Realistic: the query's features are computed on the crop itself, not cut from the map."""
    gray = smooth_noise((300, 360), 8, sigma=1.5) * 40 + 128
    y0, x0 = 91, 133
    crop = gray[y0:y0 + 120, x0:x0 + 160] * 1.2 + 7
    for feature in (i20_ratio, log_enhance):
        peak = find_peak(schwartz_scores(feature(gray), feature(crop)))
        assert (peak.ix, peak.iy) == (x0, y0), feature.__name__


@pytest.mark.parametrize("image, template, message", [
    (np.zeros((10, 10)), np.zeros((11, 5)), "larger than the map"),
    (np.zeros((10, 10)), np.zeros((5, 12)), "larger than the map"),
    (np.zeros((10, 10), bool), np.zeros((5, 5)), "map: unsupported dtype bool"),
    (np.zeros((10, 10)), np.zeros((0, 5)), "template: image is empty"),
    (np.zeros((10, 10)), np.full((3, 3), np.nan), "template: image contains NaN"),
    (np.zeros((10, 10, 3)), np.zeros((3, 3)), "map: expected a 2-D"),
    ([[0.0] * 10] * 10, np.zeros((3, 3)), "map: expected a numpy array"),
])
def test_schwartz_scores_refuses_bad_input(image, template, message):
    with pytest.raises(UserError, match=message):
        schwartz_scores(image, template)


# --- find_peak ------------------------------------------------------------------------------------

def _bumps(shape, centres, heights, width=2.0):
    y, x = np.mgrid[:shape[0], :shape[1]].astype(np.float64)
    out = np.zeros(shape)
    for (cx, cy), a in zip(centres, heights):
        out += a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * width ** 2))
    return out.astype(np.float32)


def test_find_peak_is_subpixel_and_reports_the_next_distinct_peak():
    scores = _bumps((60, 80), [(30.3, 20.8), (60.0, 45.0)], [0.9, 0.6])
    peak = find_peak(scores)
    assert isinstance(peak, Peak)
    assert (peak.ix, peak.iy) == (30, 21)
    assert peak.x == pytest.approx(30.3, abs=0.1) and peak.y == pytest.approx(20.8, abs=0.1)
    assert peak.score == pytest.approx(float(scores[21, 30]))
    assert peak.second == pytest.approx(0.6, abs=1e-3)     # the other bump, not the main one's shoulder


def test_find_peak_exclusion_radius_hides_close_peaks():
    scores = _bumps((60, 80), [(30.0, 20.0), (40.0, 20.0)], [0.9, 0.7], width=1.0)
    assert find_peak(scores).second == pytest.approx(0.7, abs=1e-3)
    assert find_peak(scores, exclusion_px=12).second < 0.01


def test_find_peak_at_the_border_does_not_extrapolate():
    scores = _bumps((20, 30), [(0.0, 19.0)], [1.0])
    peak = find_peak(scores)
    assert (peak.x, peak.y) == (0.0, 19.0)


@pytest.mark.parametrize("scores", [np.zeros((5, 7), np.float32), np.zeros((0, 0), np.float32)])
def test_find_peak_of_nothing_is_score_zero(scores):
    assert find_peak(scores) == Peak.none()
    assert Peak.none().score == 0.0


def test_find_peak_refuses_bad_input():
    with pytest.raises(UserError, match="exclusion_px"):
        find_peak(np.ones((3, 3)), exclusion_px=-1)
    with pytest.raises(UserError, match="2-D"):
        find_peak(np.ones(3))


# --- phase correlation ----------------------------------------------------------------------------

@pytest.mark.parametrize("size", CROPS)
@pytest.mark.parametrize("complex_", [False, True])
def test_phase_correlation_surface_locates_a_crop(size, complex_):
    image = smooth_noise((320, 420), 12, complex_=complex_) + 3.0     # a mean the template must not need
    y0, x0 = 71, 95
    template = image[y0:y0 + size[0], x0:x0 + size[1]]
    surface = phase_correlation_surface(image, template)
    assert surface.shape == (320 - size[0] + 1, 420 - size[1] + 1) and surface.dtype == np.float32
    peak = find_peak(surface)
    assert (peak.ix, peak.iy) == (x0, y0)
    assert peak.second < 0.5 * peak.score


# --- building blocks for batches ------------------------------------------------------------------

@pytest.mark.parametrize("complex_", [False, True])
def test_a_stack_of_blocks_correlates_like_each_block_alone(complex_):
    image = smooth_noise((90, 110), 21, complex_=complex_)
    template = image[10:40, 20:60] * 2
    origins = np.array([(0, 0), (13, 7), (40, 54)])
    count = (21, 17)
    sub = (count[0] + 29, count[1] + 39)
    shape = fft_shape(sub)
    blocks = np.stack([image[y:y + sub[0], x:x + sub[1]] for y, x in origins])
    stacked = correlate(spectrum(blocks, shape), spectrum(template, shape), shape, count, real=not complex_)
    full = schwartz_scores(image, template)
    integral = energy_integral(image)
    energies = box_energies(integral, template.shape, origins, count)
    for k, (y, x) in enumerate(origins):
        alone = correlate(spectrum(blocks[k], shape), spectrum(template, shape), shape, count, real=not complex_)
        np.testing.assert_allclose(stacked[k], alone, rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(energies[k], window_energy(integral, template.shape, (y, x), count))
        scores = np.abs(stacked[k]) * inverse_norms(energies[k], 0.0) / np.sqrt(np.vdot(template, template).real)
        np.testing.assert_allclose(scores, full[y:y + count[0], x:x + count[1]], atol=1e-5)


def test_inverse_norms_are_zero_at_and_below_the_floor():
    energies = np.array([[0.0, 1e-9, 4.0], [16.0, 0.25, 2.0]])
    out = inverse_norms(energies, 0.25)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [[0, 0, 0.5], [0.25, 0, 1 / np.sqrt(2)]], rtol=1e-6)
