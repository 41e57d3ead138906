"""Features of thesis Section 4.1 / 4.2.2 against planted truth: gray, normalization, LoG, I20."""

import math

import numpy as np
import pytest

from groundmap.datasets import UserError
from groundmap.methods.core._features import (
    as_feature,
    i20_angle,
    i20_ratio,
    log_enhance,
    log_kernel,
    normalize_gray,
    orientation_tensor,
    to_gray,
)
from support.textures import smooth_noise

# The 5×5 LoG kernel printed in thesis Section 4.3.1 (σ = 0.25).
THESIS_H = np.full((5, 5), 1.2663)
THESIS_H[2, 2] = -30.6908
THESIS_H[1, 2] = THESIS_H[3, 2] = THESIS_H[2, 1] = THESIS_H[2, 3] = 1.3413


def _gray_texture(shape=(96, 128), seed=0):
    """A gray floor around 128 (σ ≈ 40 · blurred noise's)."""
    return smooth_noise(shape, seed, sigma=1.5) * 40 + 128


def _stripes(theta, shape=(96, 96), period=7.0):
    """cos(k·x) with k pointing along θ (x = column, y = row): linearly symmetric."""
    y, x = np.mgrid[:shape[0], :shape[1]].astype(np.float64)
    phase = 2 * np.pi / period * (x * math.cos(theta) + y * math.sin(theta))
    return (128 + 60 * np.cos(phase)).astype(np.float32)


# --- to_gray -----------------------------------------------------------------------------------

@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64, np.int32])
def test_to_gray_keeps_gray_values(dtype):
    image = (np.arange(12 * 7).reshape(12, 7) % 200).astype(dtype)
    gray = to_gray(image)
    assert gray.dtype == np.float32 and gray.shape == (12, 7)
    np.testing.assert_array_equal(gray, image.astype(np.float32))
    np.testing.assert_array_equal(to_gray(image[:, :, None]), gray)


def test_to_gray_uses_opencv_weights_on_bgr():
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[0, 0] = (255, 0, 0)      # blue
    bgr[1, 1] = (0, 255, 0)      # green
    bgr[2, 2] = (0, 0, 255)      # red
    gray = to_gray(bgr)
    assert gray[0, 0] == pytest.approx(0.114 * 255, abs=0.05)
    assert gray[1, 1] == pytest.approx(0.587 * 255, abs=0.05)
    assert gray[2, 2] == pytest.approx(0.299 * 255, abs=0.05)
    assert gray[3, 3] == 0


@pytest.mark.parametrize("bad, message", [
    ([[1, 2], [3, 4]], "numpy array"),
    (np.zeros(5, np.uint8), "H×W"),
    (np.zeros((4, 4, 4), np.uint8), "alpha"),
    (np.zeros((0, 5), np.uint8), "empty"),
    (np.zeros((0, 5, 3), np.uint8), "empty"),
    (np.zeros((4, 4), bool), "dtype bool"),
    (np.zeros((4, 4), np.complex64), "dtype complex64"),
    (np.zeros((4, 4), object), "dtype object"),
    (np.array([[1.0, np.nan]]), "NaN"),
    (np.full((2, 2, 3), np.inf), "NaN or inf"),
])
def test_to_gray_refuses_bad_input(bad, message):
    with pytest.raises(UserError, match=message):
        to_gray(bad)


def test_as_feature_refuses_complex_when_asked_and_converts_dtypes():
    assert as_feature(np.ones((3, 3), np.complex128)).dtype == np.complex64
    assert as_feature(np.ones((3, 3), np.uint16)).dtype == np.float32
    with pytest.raises(UserError, match="template: unsupported dtype complex64"):
        as_feature(np.ones((3, 3), np.complex64), name="template", allow_complex=False)


# --- normalization (eqs. 4.4–4.6) ----------------------------------------------------------------

@pytest.mark.parametrize("mean, std", [(128.0, 48.0), (0.0, 1.0), (100.0, 10.0)])
def test_normalize_gray_hits_target_mean_and_std(mean, std):
    out = normalize_gray(_gray_texture() * 0.3 + 17, mean=mean, std=std)
    assert out.dtype == np.float32
    assert out.mean(dtype=np.float64) == pytest.approx(mean, abs=1e-3 * std + 1e-4)
    assert out.std(dtype=np.float64) == pytest.approx(std, rel=1e-4)


def test_normalize_gray_removes_brightness_and_contrast():
    gray = _gray_texture()
    np.testing.assert_allclose(normalize_gray(gray * 0.5 + 40), normalize_gray(gray), atol=2e-3)


def test_normalize_gray_of_constant_image_is_the_target_mean():
    out = normalize_gray(np.full((8, 9), 77.0, np.float32), mean=120.0)
    np.testing.assert_array_equal(out, np.full((8, 9), 120.0, np.float32))


@pytest.mark.parametrize("kwargs", [{"std": 0.0}, {"std": -3.0}, {"mean": float("nan")}])
def test_normalize_gray_refuses_bad_targets(kwargs):
    with pytest.raises(UserError, match="normalize_gray"):
        normalize_gray(_gray_texture(), **kwargs)


# --- LoG (eq. 4.3, kernel H of 4.3.1) -------------------------------------------------------------

def test_log_kernel_matches_the_thesis_h():
    kernel = log_kernel()
    assert kernel.shape == (5, 5) and kernel.dtype == np.float64
    scale = kernel[2, 2] / THESIS_H[2, 2]
    assert scale == pytest.approx(1.0, abs=1e-4)  # same normalization constants, not only up to scale
    np.testing.assert_allclose(kernel / scale, THESIS_H, atol=1e-3 * np.abs(THESIS_H).max())
    assert kernel.sum() == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("sigma, size", [(0.15, 5), (0.35, 5), (0.25, 3), (0.25, 7), (1.0, 9)])
def test_log_kernel_is_symmetric_zero_sum_and_negative_at_centre(sigma, size):
    kernel = log_kernel(sigma=sigma, size=size)
    assert kernel.shape == (size, size)
    np.testing.assert_allclose(kernel, kernel.T, atol=1e-12)
    np.testing.assert_allclose(kernel, kernel[::-1, ::-1], atol=1e-12)
    assert kernel.sum() == pytest.approx(0.0, abs=1e-9)
    assert kernel[size // 2, size // 2] == kernel.min() < 0


@pytest.mark.parametrize("kwargs", [{"size": 4}, {"size": 1}, {"size": 5.5}, {"sigma": 0.0}, {"sigma": -1.0}])
def test_log_kernel_refuses_bad_parameters(kwargs):
    with pytest.raises(UserError, match="log_kernel"):
        log_kernel(**kwargs)


def test_log_enhance_is_the_kernel_applied_with_reflected_borders():
    gray = _gray_texture((20, 24))
    kernel = log_kernel()
    padded = np.pad(gray.astype(np.float64), 2, mode="symmetric")
    expected = np.zeros(gray.shape)
    for i in range(5):
        for j in range(5):
            expected += kernel[i, j] * padded[i:i + gray.shape[0], j:j + gray.shape[1]]
    out = log_enhance(gray)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, expected, atol=1e-3)


def test_log_enhance_of_flat_image_is_zero():
    np.testing.assert_allclose(log_enhance(np.full((10, 10), 90.0)), 0.0, atol=1e-3)


# --- orientation tensor (eqs. 4.18–4.21) ----------------------------------------------------------

@pytest.mark.parametrize("theta", [0.0, 0.3, math.pi / 4, 1.2, math.pi / 2, 2.0, 2.9])
def test_i20_angle_of_linear_symmetry_is_twice_the_direction(theta):
    i20, i11 = orientation_tensor(_stripes(theta))
    interior = (slice(16, -16), slice(16, -16))
    diff = np.angle(i20[interior] * np.exp(-2j * theta))   # wrapped angle error
    assert np.abs(diff).max() < 0.02
    # linearly symmetric: |I20| = I11 (the spectrum is a line)
    np.testing.assert_allclose(np.abs(i20[interior]), i11[interior], rtol=0.02)
    np.testing.assert_allclose(i20_angle(_stripes(theta)), np.angle(i20), atol=1e-6)


def test_orientation_tensor_types_and_i11_bounds_i20():
    i20, i11 = orientation_tensor(_gray_texture(), sigma1=0.8, sigma2=2.0)
    assert i20.dtype == np.complex64 and i11.dtype == np.float32 and i20.shape == i11.shape == (96, 128)
    assert (i11 >= 0).all()
    assert (np.abs(i20) <= i11 * (1 + 1e-5) + 1e-6 * i11.max()).all()
    # isotropic noise is far from linearly symmetric on average
    assert np.mean(np.abs(i20) / (i11 + 1e-9)) < 0.8


def test_orientation_tensor_of_ramp_has_the_ramp_gradient():
    y, x = np.mgrid[:40, :50].astype(np.float32)
    i20, i11 = orientation_tensor(3 * x + 4 * y)
    inner = (slice(10, -10), slice(10, -10))
    np.testing.assert_allclose(i11[inner], 25.0, rtol=1e-4)          # |∇f|² = 3² + 4²
    np.testing.assert_allclose(i20[inner], (3 + 4j) ** 2, rtol=1e-4)  # (f_x + i f_y)²


@pytest.mark.parametrize("s1, s2", [(2.0, 1.0), (1.0, 1.0), (0.0, 2.0), (float("nan"), 2.0)])
def test_orientation_tensor_refuses_bad_scales(s1, s2):
    with pytest.raises(UserError, match="sigma1"):
        orientation_tensor(_gray_texture(), sigma1=s1, sigma2=s2)


def test_i20_ratio_is_contrast_invariant_and_bounded():
    gray = _gray_texture()
    ratio = i20_ratio(gray)
    assert ratio.dtype == np.complex64
    assert np.abs(ratio).max() <= 1.0 + 1e-5
    np.testing.assert_allclose(i20_ratio(gray * 3 + 50), ratio, atol=1e-4)
    stripes = i20_ratio(_stripes(0.7))[16:-16, 16:-16]
    assert np.abs(stripes).min() > 0.95   # perfectly oriented → magnitude ≈ 1


@pytest.mark.parametrize("eps", [1e-3, 0.0])
def test_i20_ratio_of_constant_image_is_zero_not_nan(eps):
    ratio = i20_ratio(np.full((30, 30), 55.0, np.float32), eps=eps)
    assert np.isfinite(ratio).all()
    np.testing.assert_array_equal(ratio, 0)


def test_i20_ratio_of_flat_patch_in_texture_is_zero_not_nan():
    gray = _gray_texture()
    gray[30:70, 40:90] = 100.0
    ratio = i20_ratio(gray, eps=0.0)
    assert np.isfinite(ratio).all()
    assert np.abs(ratio[45:55, 60:70]).max() < 1e-3


def test_i20_ratio_refuses_negative_eps():
    with pytest.raises(UserError, match="eps"):
        i20_ratio(_gray_texture(), eps=-1.0)


def test_the_fast_features_are_the_orientation_tensor_s():
    """i20_ratio and i20_angle skip the complex image of orientation_tensor; their values are its."""
    gray = _gray_texture((120, 160), seed=3)
    i20, i11 = orientation_tensor(gray, sigma1=1.2, sigma2=3.0)
    low, high = float(gray.min()), float(gray.max())
    denominator = i11 + np.float32(1e-3 * float(i11.mean(dtype=np.float64)) + (1e-5 * (high - low)) ** 2)
    ratio = i20_ratio(gray, sigma1=1.2, sigma2=3.0)
    np.testing.assert_array_equal(ratio.real, i20.real / denominator)
    np.testing.assert_array_equal(ratio.imag, i20.imag / denominator)
    np.testing.assert_array_equal(i20_angle(gray, sigma1=1.2, sigma2=3.0), np.angle(i20))
    # uint8 pictures (what cameras give) come out the same as their float values
    frame = np.clip(gray, 0, 255).astype(np.uint8)
    np.testing.assert_array_equal(i20_ratio(frame), i20_ratio(frame.astype(np.float32)))
