"""Hann amplitude spectrum, peak naming and the 1x fit against signals with known answers."""

import numpy as np
import pytest

from ensemble.analysis.spectrum import (
    FLOOR_HALF_WIDTH,
    amplitude_spectrum,
    fit_1x,
    fit_harmonics,
    local_floor,
    name_frequency,
    spectrum_peaks,
)

F_RUN = 50.0  # Hz
OMEGA = 2 * np.pi * F_RUN
SPR = 64  # samples per revolution
DT = 1.0 / (F_RUN * SPR)
# (order, amplitude, phase): x = sum A cos(order Omega t + phase)
COMPONENTS = ((1.0, 1.0, 0.7), (0.5, 0.3, -1.1), (1 / 3, 0.2, 2.0))


def harmonic_sum(n_rev, t0=0.0, components=COMPONENTS):
    t = t0 + DT * np.arange(int(round(n_rev * SPR)))
    return t, sum(a * np.cos(o * OMEGA * t + ph) for o, a, ph in components)


def test_sine_amplitude_on_and_between_bins():
    # A pure sine reads its amplitude at a bin centre exactly (coherent gain 0.5 divided out);
    # between bins the two-bin Hann interpolation is exact for an isolated tone, up to the
    # leakage of the negative-frequency image (~1/(pi k^3) ~ 1e-6 at k ~ 60 bins): tol 1e-4.
    n = 4096
    for k_true in (64.0, 64.37, 64.5):
        x = 2.5 * np.cos(2 * np.pi * k_true * np.arange(n) / n + 0.4)
        df = spectrum_peaks(x, 1.0 / n)
        assert df.freq_hz[0] == pytest.approx(k_true, abs=1e-3)  # within 0.001 bin
        assert df.amplitude[0] == pytest.approx(2.5, rel=1e-4)
    raw = amplitude_spectrum(2.5 * np.sin(2 * np.pi * 64 * np.arange(n) / n) + 7.0, 1.0 / n)
    assert raw.amplitude.max() == pytest.approx(2.5, rel=1e-12)  # bin centre: exact
    assert raw.mean == pytest.approx(7.0) and raw.amplitude[0] == 0.0  # mean removed


@pytest.mark.parametrize("n_rev", [60, 61.37])
def test_harmonic_sum_peaks_are_named_with_amplitudes(n_rev):
    # 60 revolutions puts 1x, 1x/2, 1x/3 on bin centres; 61.37 puts them between bins. Lines
    # are >= 10 bins apart, where the Hann leakage of a neighbour is < 5e-4 of its amplitude,
    # so amplitudes are checked to 0.5 % and frequencies to 0.05 bin.
    _, x = harmonic_sum(n_rev)
    df = spectrum_peaks(x, DT, F_RUN)
    df_res = 1.0 / (x.size * DT)
    assert list(df.label[:3]) == ["1x", "1x/2", "1x/3"]
    for (order, amp, _), row in zip(COMPONENTS, df.itertuples(), strict=False):
        assert row.amplitude == pytest.approx(amp, rel=5e-3)
        assert row.freq_hz == pytest.approx(order * F_RUN, abs=0.05 * df_res)
        assert row.order == pytest.approx(order, abs=0.05 * df_res / F_RUN)
    assert (df.amplitude[3:] < 1e-2).all()  # nothing else of any size


def test_name_frequency_rationals_and_combinations():
    tol = 0.1  # Hz
    assert name_frequency(100.0, F_RUN, tol)[0] == "2x"
    assert name_frequency(4 / 3 * F_RUN + 0.05, F_RUN, tol)[0] == "4x/3"
    assert name_frequency(F_RUN / 12, F_RUN, tol)[0] == "1x/12"
    assert name_frequency(5 / 12 * F_RUN, F_RUN, tol)[0] == "5x/12"
    assert name_frequency(F_RUN / 13, F_RUN, tol)[0] == ""  # denominator above 12
    assert name_frequency(F_RUN * 0.6180339887, F_RUN, tol)[0] == ""  # golden mean: no match
    fn = (23.0,)
    assert name_frequency(23.0, F_RUN, tol, natural_hz=fn)[0] == "fn1"
    assert name_frequency(27.0, F_RUN, tol, natural_hz=fn)[0] == "1x-fn1"
    assert name_frequency(123.0, F_RUN, tol, natural_hz=fn)[0] == "2x+fn1"
    # the simplest candidate wins (complexity q for p/q, 1 for fn_i, 1 + m for m x +- fn_i):
    # 25 Hz with fn1 = 60.02 Hz: '1x/2' (2) beats 'fn1-1x' = 10.02 (no) and '2x-fn1' = 39.98 (no)
    assert name_frequency(25.0, F_RUN, tol, natural_hz=(60.02,))[0] == "1x/2"
    # equal complexity (1x/2 and fn1-1x = 25.02 Hz with fn1 = 75.02 Hz): the closest wins
    assert name_frequency(25.0, F_RUN, tol, natural_hz=(75.02,))[0] == "1x/2"
    assert name_frequency(25.02, F_RUN, tol, natural_hz=(75.02,))[0] == "fn1-1x"
    # a natural frequency (complexity 1) outranks the subharmonic 1x/2 within tolerance
    assert name_frequency(25.0, F_RUN, tol, natural_hz=(24.98,))[0] == "fn1"


def test_peaks_with_natural_frequency_combination():
    # 1x and a 1x - fn1 line at fn1 = 17.3 Hz (not a rational of 50 Hz with q <= 12 within
    # half a bin: df = 50/200 Hz, tolerance 0.125 Hz)
    t = DT * np.arange(200 * SPR)
    x = np.cos(OMEGA * t) + 0.1 * np.cos(2 * np.pi * (F_RUN - 17.3) * t)
    df = spectrum_peaks(x, DT, F_RUN, natural_hz=(17.3,))
    assert list(df.label[:2]) == ["1x", "1x-fn1"]
    assert df.amplitude[1] == pytest.approx(0.1, rel=5e-3)


def test_fit_1x_amplitude_and_phase():
    # With the other orders in the model the least-squares fit is exact (round-off ~1e-12);
    # t0 != 0 checks that the phase refers to absolute time, x = A cos(Omega t + phase).
    t0 = 0.0137
    t, x = harmonic_sum(37.3, t0=t0)
    fit = fit_1x(x, DT, OMEGA, t0=t0, other_orders=(0.5, 1 / 3))
    assert fit.amplitude == pytest.approx(1.0, abs=1e-10)
    assert fit.phase == pytest.approx(0.7, abs=1e-10)
    assert fit.n_rev == pytest.approx(36.0)  # integer number of common periods of 1x, 1x/2, 1x/3
    fits = fit_harmonics(x, DT, OMEGA, t0=t0, orders=(1.0, 0.5, 1 / 3))
    for (_, amp, ph), f in zip(COMPONENTS, fits, strict=True):
        assert f.amplitude == pytest.approx(amp, abs=1e-10)
        assert np.angle(np.exp(1j * (f.phase - ph))) == pytest.approx(0.0, abs=1e-10)
    # pure 1x over whole revolutions, alone: exact; a sine is cos(. - pi/2)
    t = DT * np.arange(10 * SPR)
    fit = fit_1x(3.0 * np.sin(OMEGA * t) + 0.5, DT, OMEGA)
    assert (fit.amplitude, fit.phase, fit.mean) == pytest.approx((3.0, -np.pi / 2, 0.5),
                                                                 abs=1e-10)
    with pytest.raises(ValueError):
        fit_1x(np.ones(10), DT, OMEGA)  # shorter than one revolution


def test_local_maxima_are_scipys_find_peaks():
    # The NumPy peak finder must pick exactly scipy.signal.find_peaks(height, distance)'s
    # indices: on noise, on coarsely quantised records (plateaus, and ties that the distance
    # rule breaks by np.argsort's order), with NaN, and on a real spectrum.
    from scipy.signal import find_peaks

    from ensemble.analysis.spectrum import local_maxima

    rng = np.random.default_rng(7)
    cases = [rng.normal(size=n) for n in (0, 1, 2, 3, 5, 50, 2049)]
    cases += [np.round(rng.normal(size=400) * q) for q in (1.0, 2.0, 4.0)]
    cases += [np.repeat(rng.integers(0, 3, 60), rng.integers(1, 4, 60)).astype(float)]
    nan = rng.normal(size=300)
    nan[rng.integers(0, 300, 20)] = np.nan
    cases.append(nan)
    _, x = harmonic_sum(40)
    cases.append(amplitude_spectrum(x + 1e-3 * rng.normal(size=x.size), DT).amplitude)
    for x in cases:
        for height in (-np.inf, 0.0, 0.5, np.nanmax(x) * 1e-3 if x.size else 0.0):
            for distance in (1, 2, 3, 5):
                want, _ = find_peaks(x, height=height, distance=distance)
                got = local_maxima(x, height, distance)
                np.testing.assert_array_equal(got, want, err_msg=f"{x.size} {height} {distance}")



def test_local_floor_is_the_mirrored_running_median_at_every_length():
    """local_floor against the running median written out (the record mirrored about its
    ends, repeated as often as the window needs): short records (under the 33-bin window,
    where scipy 1.17's median_filter returned unset memory for 2 and 4 samples) and long."""
    rng = np.random.default_rng(3)
    for n in [1, 2, 3, 4, 5, 8, 16, 32, 33, 34, 65, 200]:
        for _ in range(5):
            x = rng.random(n)
            h = FLOOR_HALF_WIDTH
            expected = []
            for i in range(n):
                window = []
                for j in range(i - h, i + h + 1):
                    j %= 2 * n
                    window.append(x[j] if j < n else x[2 * n - 1 - j])
                expected.append(np.median(window))
            np.testing.assert_array_equal(local_floor(x), expected, err_msg=f"{n} samples")
