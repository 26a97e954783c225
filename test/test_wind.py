"""The air-velocity models: steady profile, 1-cosine gusts and their sum (parachute_sim.physics.wind)."""

import math

import numpy as np
import pytest

from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.wind import (
    AirVelocity,
    Gust,
    air_velocity,
    gusts,
    one_minus_cosine_gust,
    steady_wind,
)

NO_GUSTS = (np.zeros(0),) * 4


def test_power_law_equals_wind_speed_at_the_reference_height_and_is_zero_at_and_below_ground():
    h = np.array([-5.0, 0.0, 10.0, 2.5, 160.0])
    w_y, w_up = steady_wind(h, 6.0, 10.0, 1.0 / 7.0, 1.0, -0.4)
    assert w_y[0] == 0.0 and w_y[1] == 0.0
    assert w_y[2] == pytest.approx(6.0, rel=1e-15)
    assert w_y[3] == pytest.approx(6.0 * 0.25 ** (1.0 / 7.0), rel=1e-14)
    assert w_y[4] == pytest.approx(6.0 * 2.0 ** (4.0 / 7.0), rel=1e-14)      # 16^(1/7) = 2^(4/7)
    assert np.all(w_up == -0.4)
    # floats give the same values as arrays
    assert steady_wind(2.5, 6.0, 10.0, 1.0 / 7.0, 1.0, -0.4) == pytest.approx((w_y[3], -0.4), rel=1e-15)


def test_uniform_wind_is_the_same_at_every_height():
    w_y, w_up = steady_wind(np.array([1.0, 10.0, 500.0]), 4.0, 10.0, 1.0 / 7.0, 0.0, 1.5)
    assert np.all(w_y == 4.0) and np.all(w_up == 1.5)


def test_one_minus_cosine_shape_peak_ends_and_outside():
    t0, D, A = 2.0, 4.0, -3.0
    w, dw = one_minus_cosine_gust(np.array([t0 - 0.5, t0, t0 + D / 2, t0 + D, t0 + D + 0.5]), t0, D, A)
    assert w[2] == pytest.approx(A, rel=1e-15)                      # peak A at t0 + D/2
    assert w[0] == 0.0 and w[4] == 0.0 and dw[0] == 0.0 and dw[4] == 0.0
    assert abs(w[1]) < 1e-15 and abs(w[3]) < 1e-14                   # zero at both ends
    assert abs(dw[1]) < 1e-14 and abs(dw[3]) < 1e-14                 # and zero slope there
    assert abs(dw[2]) < 1e-14                                         # flat at the peak
    quarter, _ = one_minus_cosine_gust(t0 + D / 4, t0, D, A)
    assert quarter == pytest.approx(A / 2, rel=1e-14)


def test_gust_derivative_matches_a_central_difference():
    t0, D, A = 1.0, 3.0, 2.5
    t = np.linspace(t0 + 0.01, t0 + D - 0.01, 57)
    step = 1e-5
    _, dw = one_minus_cosine_gust(t, t0, D, A)
    w_plus, _ = one_minus_cosine_gust(t + step, t0, D, A)
    w_minus, _ = one_minus_cosine_gust(t - step, t0, D, A)
    np.testing.assert_allclose(dw, (w_plus - w_minus) / (2 * step), rtol=0, atol=1e-8)


def test_gusts_add_by_direction():
    starts, durations = np.array([0.0, 1.0, 2.0]), np.array([4.0, 2.0, 6.0])
    amplitudes, vertical = np.array([3.0, -1.0, 2.0]), np.array([0.0, 0.0, 1.0])
    for t in (0.5, 1.7, 2.0, 3.3, 5.0, 9.0):
        singles = [one_minus_cosine_gust(t, s, d, a) for s, d, a in zip(starts, durations, amplitudes)]
        w_y, w_up, dw_y, dw_up = gusts(t, starts, durations, amplitudes, vertical)
        assert w_y == pytest.approx(singles[0][0] + singles[1][0], abs=1e-15)
        assert dw_y == pytest.approx(singles[0][1] + singles[1][1], abs=1e-15)
        assert w_up == pytest.approx(singles[2][0], abs=1e-15)
        assert dw_up == pytest.approx(singles[2][1], abs=1e-15)


def test_air_velocity_sums_steady_gusts_and_turbulence_and_steady_wind_has_no_acceleration():
    field = AirVelocity(wind_speed=5.0, profile="power_law", wind_vertical=0.3).with_gust(
        Gust(start=1.0, duration=4.0, amplitude=2.0, direction="vertical")).with_gust(
        Gust(start=0.0, duration=2.0, amplitude=-1.0))
    turbulence = (0.1, -0.2, 0.05, 0.07)
    t, h = 3.0, 40.0
    w_y, w_up, dw_y, dw_up = field.at(t, h, turbulence)
    assert w_y == pytest.approx(5.0 * 4.0 ** (1 / 7) + 0.1, rel=1e-14)         # gust 2 is over
    assert w_up == pytest.approx(0.3 + 2.0 - 0.2, rel=1e-14)                   # vertical gust at peak
    assert dw_y == pytest.approx(0.05, abs=1e-14)
    assert dw_up == pytest.approx(0.07, abs=1e-14)
    # the steady wind alone: no acceleration at any height or time
    steady = AirVelocity(wind_speed=5.0, profile="power_law", wind_vertical=0.3)
    for t, h in ((0.0, 1.0), (7.0, 300.0)):
        assert steady.at(t, h)[2:] == (0.0, 0.0)


def test_air_velocity_derivative_is_the_time_derivative_of_the_field():
    field = AirVelocity(wind_speed=3.0, profile="power_law").with_gust(
        Gust(1.0, 4.0, 3.0)).with_gust(Gust(2.0, 3.0, -1.5, "vertical"))
    step = 1e-5
    for t in (1.3, 2.9, 4.4):
        _, _, dw_y, dw_up = field.at(t, 50.0)
        plus, minus = field.at(t + step, 50.0), field.at(t - step, 50.0)
        assert dw_y == pytest.approx((plus[0] - minus[0]) / (2 * step), abs=1e-8)
        assert dw_up == pytest.approx((plus[1] - minus[1]) / (2 * step), abs=1e-8)


def test_python_and_compiled_give_the_same_values():
    numba = pytest.importorskip("numba")
    assert isinstance(air_velocity, numba.core.registry.CPUDispatcher)
    args = (2.5, 50.0, 5.0, 10.0, 1 / 7, 1.0, 0.5, np.array([1.0, 2.0]), np.array([4.0, 2.0]),
            np.array([3.0, -1.0]), np.array([0.0, 1.0]), 0.1, 0.2, 0.3, 0.4)
    assert air_velocity(*args) == air_velocity.py_func(*args)


@pytest.mark.parametrize("make", [lambda: Gust(0.0, 0.0, 3.0), lambda: Gust(0.0, -1.0, 3.0),
                                  lambda: Gust(0.0, 1.0, 3.0, "sideways"),
                                  lambda: AirVelocity(profile="log"),
                                  lambda: AirVelocity(reference_height=0.0)])
def test_bad_gusts_and_profiles_are_refused(make):
    with pytest.raises(ParachuteSimError):
        make()


def test_no_gusts_and_no_wind_is_still_air():
    assert air_velocity(3.0, 100.0, 0.0, 10.0, 1 / 7, 0.0, 0.0, *NO_GUSTS, 0.0, 0.0, 0.0, 0.0) == (
        0.0, 0.0, 0.0, 0.0)
    assert math.isfinite(AirVelocity().at(1e6, -1.0)[0])
