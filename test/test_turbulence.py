"""Dryden turbulence (parachute_sim.physics.turbulence) against MIL-F-8785C / MIL-HDBK-1797.

The spectra are written out here from the handbook formulas (not taken from the module), and the
intensities and scale lengths are checked against values computed by hand from the handbook.
"""

import math

import numpy as np
import pytest
from scipy import integrate, signal

from parachute_sim.physics import turbulence
from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.turbulence import DrydenTurbulence, dryden_intensities, dryden_psd

FT = 0.3048
KT = 1852.0 / 3600.0
DT = 0.1                     # s, sample step of the statistical runs
N = 2 ** 21                  # samples per statistical run (about 2.4 days of flight at 0.1 s)


def handbook_spectra(omega, V, sigma_u, sigma_w, L_u, L_w):
    """MIL-F-8785C Dryden spectra, one-sided, rad/s."""
    phi_u = sigma_u ** 2 * 2 * L_u / (math.pi * V) / (1 + (L_u * omega / V) ** 2)
    phi_w = (sigma_w ** 2 * L_w / (math.pi * V) * (1 + 3 * (L_w * omega / V) ** 2)
             / (1 + (L_w * omega / V) ** 2) ** 2)
    return phi_u, phi_w


# (height m, airspeed m/s, level, seed): low altitude (100 m = 328 ft), high altitude (1000 m = 3281 ft)
CASES = {"low": (100.0, 5.0, "moderate", 7), "high": (1000.0, 6.0, "severe", 11)}


@pytest.fixture(scope="module", params=sorted(CASES))
def long_run(request):
    h, V, level, seed = CASES[request.param]
    u, w = DrydenTurbulence(level, seed=seed, dt=DT, h=h).block(V, h, N)
    return h, V, level, u, w


def test_hand_computed_intensities_and_scale_lengths():
    # low altitude, h = 100 ft, light (W20 = 15 kt = 25.3171 ft/s): sigma_w = 2.53171 ft/s,
    # 0.177 + 0.0823 = 0.2593, sigma_u = 2.53171 / 0.2593^0.4 = 4.34404 ft/s,
    # L_u = 100 / 0.2593^1.2 = 505.169 ft, L_w = 100 ft
    assert dryden_intensities(100 * FT, "light") == pytest.approx(
        (4.34404 * FT, 2.53171 * FT, 505.169 * FT, 100 * FT), rel=2e-5)
    # below the lower limit of 10 ft the values at 10 ft: moderate, sigma_w = 5.06343 ft/s,
    # 0.177 + 0.00823 = 0.18523, sigma_u = 5.06343 / 0.18523^0.4 = 9.93940 ft/s, L_u = 75.6391 ft
    expected_10ft = (9.93940 * FT, 5.06343 * FT, 75.6391 * FT, 10 * FT)
    assert dryden_intensities(10 * FT, "moderate") == pytest.approx(expected_10ft, rel=2e-5)
    assert dryden_intensities(1.0, "moderate") == pytest.approx(expected_10ft, rel=2e-5)
    assert dryden_intensities(0.0, "moderate") == pytest.approx(expected_10ft, rel=2e-5)
    # 1000 ft: sigma_u = sigma_w = 0.1 W20, L_u = L_w = 1000 ft (0.177 + 0.823 = 1)
    assert dryden_intensities(1000 * FT, "severe") == pytest.approx(
        (7.59514 * FT, 7.59514 * FT, 1000 * FT, 1000 * FT), rel=2e-5)
    # 5000 ft, moderate (1e-3): 10.6 ft/s at 3750 ft, 10.1 at 7500 ft -> 10.6 - 0.5/3 = 10.4333
    assert dryden_intensities(5000 * FT, "moderate") == pytest.approx(
        (10.43333 * FT, 10.43333 * FT, 1750 * FT, 1750 * FT), rel=2e-5)
    # 2000 ft, light (1e-2): 6.9 at 1750 ft, 7.4 at 3750 ft -> 6.9 + 0.5 / 8 = 6.9625 ft/s
    assert dryden_intensities(2000 * FT, "light") == pytest.approx(
        (6.9625 * FT, 6.9625 * FT, 1750 * FT, 1750 * FT), rel=2e-5)
    # 1500 ft, severe: halfway between 1000 ft (7.59514 ft/s, 1000 ft) and 2000 ft (17.6 + 5.4 / 8 =
    # 18.275 ft/s, 1750 ft): 12.93507 ft/s, 1375 ft
    assert dryden_intensities(1500 * FT, "severe") == pytest.approx(
        (12.93507 * FT, 12.93507 * FT, 1375 * FT, 1375 * FT), rel=2e-5)
    # 30000 ft, severe: 23.0 ... 20.0 at 25000 ft, 16.0 at 35000 ft -> 18.0 ft/s
    assert dryden_intensities(30000 * FT, "severe")[:2] == pytest.approx((18.0 * FT, 18.0 * FT), rel=1e-12)
    assert dryden_intensities(300.0, "none")[:2] == (0.0, 0.0)


def test_module_spectra_integrate_to_sigma_squared():
    sigma_u, sigma_w, _, _ = dryden_intensities(100.0, "moderate")
    for k, sigma in enumerate((sigma_u, sigma_w)):
        total, _ = integrate.quad(lambda om: dryden_psd(om, 5.0, 100.0, "moderate")[k], 0, np.inf,
                                  limit=200)
        assert total == pytest.approx(sigma ** 2, rel=1e-6)


def test_variance_is_sigma_squared(long_run):
    h, V, level, u, w = long_run
    sigma_u, sigma_w, _, _ = dryden_intensities(h, level)
    assert np.var(u) == pytest.approx(sigma_u ** 2, rel=0.10)
    assert np.var(w) == pytest.approx(sigma_w ** 2, rel=0.10)
    assert abs(np.mean(u)) < 0.1 * sigma_u and abs(np.mean(w)) < 0.1 * sigma_w


def test_spectra_match_the_dryden_formula_over_a_decade(long_run):
    h, V, level, u, w = long_run
    sigma_u, sigma_w, L_u, L_w = dryden_intensities(h, level)
    f, p_u = signal.welch(u, fs=1 / DT, nperseg=2 ** 13)
    _, p_w = signal.welch(w, fs=1 / DT, nperseg=2 ** 13)
    omega = 2 * math.pi * f
    band = (omega >= 0.1) & (omega <= 1.0)          # rad/s; Nyquist pi / DT = 31 rad/s
    assert band.sum() > 100
    phi_u, phi_w = handbook_spectra(omega[band], V, sigma_u, sigma_w, L_u, L_w)
    # Welch's one-sided density per Hz -> per rad/s
    np.testing.assert_allclose(p_u[band] / (2 * math.pi) / phi_u, 1.0, atol=0.25)
    np.testing.assert_allclose(p_w[band] / (2 * math.pi) / phi_w, 1.0, atol=0.25)


def test_ensemble_over_seeds_has_sigma_from_the_start():
    h, V = 100.0, 5.0
    sigma_u, sigma_w, _, _ = dryden_intensities(h, "light")
    seeds = 3000
    first = np.empty((seeds, 2))
    later = np.empty((seeds, 2))
    for seed in range(seeds):
        g = DrydenTurbulence("light", seed, 0.02, h=h, block=16)
        first[seed] = g.sample
        for _ in range(5):
            g.advance(V, h)
        later[seed] = g.sample
    bound = 4 * math.sqrt(2 / seeds)                 # 4 standard errors of a variance estimate
    for sample in (first, later):
        assert np.var(sample[:, 0]) / sigma_u ** 2 == pytest.approx(1, abs=bound)
        assert np.var(sample[:, 1]) / sigma_w ** 2 == pytest.approx(1, abs=bound)


def test_same_seed_gives_the_same_samples_bit_for_bit_however_requested():
    one = DrydenTurbulence("severe", 42, 0.01, h=50.0)
    a_u, a_w = one.block(6.0, 50.0, 5000)
    two = DrydenTurbulence("severe", 42, 0.01, h=50.0)
    steps = np.array([two.advance(6.0, 50.0) for _ in range(5000)])
    assert one.sample == two.sample
    np.testing.assert_array_equal(a_u, steps[:, 0])
    np.testing.assert_array_equal(a_w, steps[:, 1])
    three = DrydenTurbulence("severe", 42, 0.01, h=50.0)
    b_u, b_w = three.block(6.0, 50.0, 1234)
    c_u, c_w = three.block(6.0, 50.0, 5000 - 1234)
    np.testing.assert_array_equal(np.concatenate([b_u, c_u]), a_u)
    np.testing.assert_array_equal(np.concatenate([b_w, c_w]), a_w)


def test_different_seeds_are_uncorrelated():
    h, V = 100.0, 20.0
    a_u, a_w = DrydenTurbulence("moderate", 1, DT, h=h).block(V, h, 2 ** 18)
    b_u, b_w = DrydenTurbulence("moderate", 2, DT, h=h).block(V, h, 2 ** 18)
    assert not np.array_equal(a_u, b_u)
    for x, y in ((a_u, b_u), (a_w, b_w), (a_u, a_w)):
        assert abs(np.corrcoef(x, y)[0, 1]) < 0.05


def test_discrete_noise_covariance_is_the_integral():
    # Q = int_0^dt e^{A s} B B^T e^{A^T s} ds of the unit-scale w filter, in b = V dt / L:
    # e^{A s} B = sqrt(2 b_w) e^{-b_w s} (1, b_w s)
    for b in (1e-6, 1e-3, 0.0999, 0.1, 0.1001, 0.7, 3.0):
        q = [integrate.quad(lambda x, n=n: 2 * x ** n * math.exp(-2 * x), 0, b, epsabs=0,
                            epsrel=1e-13)[0] for n in (0, 1, 2)]
        assert turbulence._noise_covariance(b) == pytest.approx(tuple(q), rel=1e-10)


def test_interpolation_between_samples_and_its_slope():
    g = DrydenTurbulence("moderate", 3, 0.05, h=200.0)
    assert g.at(0.0) == (g.sample[0], g.sample[1], 0.0, 0.0)
    s0 = g.sample
    s1 = g.advance(6.0, 200.0)
    u, w, du, dw = g.at(0.02)
    assert du == pytest.approx((s1[0] - s0[0]) / 0.05, rel=1e-12)
    assert dw == pytest.approx((s1[1] - s0[1]) / 0.05, rel=1e-12)
    assert u == pytest.approx(s0[0] + 0.4 * (s1[0] - s0[0]), rel=1e-12)
    assert w == pytest.approx(s0[1] + 0.4 * (s1[1] - s0[1]), rel=1e-12)
    assert g.at(0.05)[:2] == pytest.approx(s1, rel=1e-12)


def test_no_turbulence_is_zero_and_bad_arguments_are_refused():
    u, w = DrydenTurbulence("none", 0, 0.02, h=100.0).block(5.0, 100.0, 100)
    assert not u.any() and not w.any()
    for args in (("gusty", 0, 0.02), ("light", -1, 0.02), ("light", 1.5, 0.02), ("light", True, 0.02),
                 ("light", 0, 0.0), ("light", 0, math.nan)):
        with pytest.raises(ParachuteSimError):
            DrydenTurbulence(*args)
