"""Motion type of one variant: 'P1'..'Pn', 'quasi-periodic', 'chaotic' or 'transient'.

Order of decisions (``classify_motion``):

1. Steady state (``steady.check_steady``) on the Poincare record: not steady -> 'transient'
   (a periodic orbit that still drifts by more than the repeat tolerance or whose period is not
   resolved from a smaller one; an aperiodic record whose statistics or line amplitudes change
   between halves, that has a significant trend, or whose slowest motion completes fewer than
   eight cycles in the record).
2. Period (``poincare.detect_period``): smallest p <= max_period that repeats within 1e-3 of the
   attractor extent -> 'P{p}'. A period above max_period is aperiodic here; the indicators then
   normally find it regular, i.e. 'quasi-periodic'.
3. Aperiodic: three independent indicators (``chaos``), each 'chaotic' or 'regular':
   zero_one (median over channels of the 0-1 test K > 0.5), lyapunov (largest exponent per
   revolution > 0.05: from the twin separation if given, else Rosenstein on the Poincare samples)
   and spectrum (median over channels of the broadband fraction of the Poincare samples > 0.01).
   The majority of the available indicators decides ('chaotic' or 'quasi-periodic'); with an
   even split the first available in the priority twin lyapunov > zero_one > spectrum >
   Rosenstein lyapunov decides (the twin measures divergence directly; the 0-1 test is the most
   robust on short records). The 0-1 test needs >= 100 revolutions; >= 200 are recommended.

``decided_by`` names the step (and for step 3 the vote) that fixed the label; every indicator
that was evaluated is in ``indicators`` with its number, threshold and verdict.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from . import chaos
from .poincare import FLOOR_REL, MAX_PERIOD, RTOL, as_samples
from .spectrum import spectrum_peaks
from .steady import RATIO_TOL, SLOW_TOL, SteadyState, check_steady


@dataclass(frozen=True)
class Indicator:
    """One number behind a label and what it says."""

    value: float
    threshold: float
    verdict: str  # 'steady' | 'transient' | 'P3' | 'aperiodic' | 'chaotic' | 'regular'
    note: str = ""


@dataclass(frozen=True)
class Classification:
    """Label of a variant's motion with the indicators that decided it."""

    motion: str  # 'P1'..'Pn' | 'quasi-periodic' | 'chaotic' | 'transient'
    period: int | None
    indicators: dict[str, Indicator]
    decided_by: str
    steady: SteadyState
    peaks: pd.DataFrame | None = field(default=None, compare=False)  # time-series spectrum

    def table(self) -> pd.DataFrame:
        """Indicators as rows: name, value, threshold, verdict, note."""
        return pd.DataFrame([(k, v.value, v.threshold, v.verdict, v.note)
                             for k, v in self.indicators.items()],
                            columns=["indicator", "value", "threshold", "verdict", "note"])


def _chaos_indicators(s: np.ndarray, twin, twin_renormalised, twin_d0, seed) -> dict:
    out: dict[str, Indicator] = {}
    cols = [s[:, c] for c in range(s.shape[1]) if np.ptp(s[:, c]) > 0]
    if s.shape[0] >= 100 and cols:
        ks = [chaos.zero_one_test(x, seed=seed).K for x in cols]
        k = float(np.median(ks))
        out["zero_one"] = Indicator(k, chaos.K_CHAOTIC, "chaotic" if k > chaos.K_CHAOTIC
                                    else "regular", f"median K over {len(ks)} channel(s)")
    if twin is not None:
        ly = chaos.lyapunov_from_separation(twin, is_log=True, renormalised=twin_renormalised,
                                            d0=twin_d0)
        out["lyapunov"] = Indicator(ly.per_sample, chaos.LYAP_CHAOTIC, ly.verdict,
                                    f"{ly.method}, per revolution")
    else:
        try:
            ly = chaos.lyapunov_rosenstein(s, dt=1.0)
            out["lyapunov"] = Indicator(ly.per_sample, chaos.LYAP_CHAOTIC, ly.verdict,
                                        "rosenstein on Poincare samples, per revolution")
        except ValueError as err:
            out["lyapunov"] = Indicator(float("nan"), chaos.LYAP_CHAOTIC, "unavailable", str(err))
    if cols:
        bb = float(np.median([chaos.spectral_indicator(x).broadband_fraction for x in cols]))
        out["spectrum"] = Indicator(bb, chaos.BROADBAND_CHAOTIC,
                                    "chaotic" if bb > chaos.BROADBAND_CHAOTIC else "regular",
                                    "median broadband fraction of the Poincare samples")
    return out


def _vote(ind: dict[str, Indicator], twin_given: bool) -> tuple[str, str]:
    names = [n for n in ("zero_one", "lyapunov", "spectrum")
             if n in ind and ind[n].verdict in ("chaotic", "regular")]
    if not names:
        raise ValueError("aperiodic record too short for the chaos indicators (need >= 100 rev)")
    chaotic = [n for n in names if ind[n].verdict == "chaotic"]
    regular = [n for n in names if ind[n].verdict == "regular"]
    if len(chaotic) != len(regular):
        win = "chaotic" if len(chaotic) > len(regular) else "regular"
        how = f"majority {max(len(chaotic), len(regular))}/{len(names)}"
    else:
        order = (["lyapunov"] if twin_given else []) + ["zero_one", "spectrum", "lyapunov"]
        first = next(n for n in order if n in names)
        win, how = ind[first].verdict, f"tie {len(chaotic)}/{len(names)}, priority {first}"
    votes = ", ".join(f"{n}={ind[n].verdict}" for n in names)
    motion = "chaotic" if win == "chaotic" else "quasi-periodic"
    return motion, f"chaos indicators, {how}: {votes}"


# Many arguments on purpose: keyword-only classifier options, each with a default.
def classify_motion(  # noqa: PLR0913
        poincare_samples: np.ndarray,
        *,
        max_period: int = MAX_PERIOD,
        time_series: np.ndarray | None = None,
        dt: float | None = None,
        f_run: float | None = None,
        natural_hz: tuple[float, ...] = (),
        twin_log_separation: np.ndarray | None = None,
        twin_renormalised: bool = False,
        twin_d0: float | np.ndarray | None = None,
        channel_scale: np.ndarray | None = None,
        rtol: float = RTOL,
        floor_rel: float = FLOOR_REL,
        atol: float | np.ndarray = 0.0,
        seed: int = 0,
        ) -> Classification:
    """Classify a variant from its once-per-revolution samples (n_rev, n_channels).

    time_series (n_t,) or (n_t, c) sampled every dt [s] only feeds the labelled spectrum
    ``peaks`` (f_run [Hz], natural_hz for combination names). twin_log_separation: natural log of
    the twin separation once per revolution (contract of ``chaos.lyapunov_from_separation``;
    renormalised twins need twin_d0). channel_scale: per-channel attractor size (e.g.
    ``poincare.attractor_scale`` of the recorded histories), recommended when a channel can be
    ~0 at the section. Decision order and thresholds: module docstring.
    """
    s = as_samples(poincare_samples)
    st = check_steady(s, max_period=max_period, rtol=rtol, floor_rel=floor_rel, atol=atol,
                      channel_scale=channel_scale)
    pc = st.period_check
    ind: dict[str, Indicator] = {}
    if st.period is not None:
        value, thr, what = st.drift, rtol, "raw repeat residual"
    elif st.reason == "slow content":
        value, thr, what = st.slow, SLOW_TOL, "share of a channel's variance below 8 cycles"
    else:
        value, thr, what = max(st.spread_ratio, st.extent_ratio), RATIO_TOL, "halves ratio"
    ind["steady"] = Indicator(value, thr, "steady" if st.steady else "transient",
                              f"{st.reason}; value = {what}")
    best = np.minimum(pc.residual, pc.detrended)
    ind["period"] = Indicator(float(best[pc.period - 1] if pc.period else best.min()), rtol,
                              f"P{pc.period}" if pc.period else "aperiodic",
                              f"repeat residual over the last {pc.n_tail} revolutions")
    peaks = None
    if time_series is not None and dt is not None:
        ts = as_samples(time_series)
        frames = [spectrum_peaks(ts[:, c], dt, f_run, natural_hz=natural_hz).assign(channel=c)
                  for c in range(ts.shape[1])]
        peaks = pd.concat(frames, ignore_index=True)
    if not st.steady:
        return Classification("transient", None, ind, f"steady-state check ({st.reason})", st,
                              peaks)
    if pc.period is not None:
        return Classification(f"P{pc.period}", pc.period, ind,
                              f"period detection (P{pc.period} repeats within rtol={rtol:g})",
                              st, peaks)
    ind.update(_chaos_indicators(s, twin_log_separation, twin_renormalised, twin_d0, seed))
    motion, how = _vote(ind, twin_log_separation is not None)
    return Classification(motion, None, ind, how, st, peaks)


def classify_channel(
    displacement: np.ndarray,
    velocity: np.ndarray | None = None,
    *,
    time_series: np.ndarray | None = None,
    dt: float | None = None,
    **kwargs,
) -> Classification:
    """Motion judged from one DOF alone (e.g. ``motion_y23``): its Poincare displacement samples,
    with the velocity samples of the same DOF when given (recommended).

    A single scalar channel of a P2 orbit can repeat every revolution if its two points happen to
    have equal values (then 'P1'); with the velocity as well, both must repeat. time_series is the
    displacement history of the same DOF (dt [s]); unless channel_scale is passed, its
    peak-to-peak (and that of its numerical derivative, for the velocity) over the last half is
    the channel scale. Other keywords go to ``classify_motion``.
    """
    cols = [np.asarray(displacement, dtype=np.float64).ravel()]
    if velocity is not None:
        cols.append(np.asarray(velocity, dtype=np.float64).ravel())
    if time_series is not None and dt is not None and "channel_scale" not in kwargs:
        y = np.asarray(time_series, dtype=np.float64).ravel()
        tail = y[y.size // 2:]
        scale = [np.ptp(tail)]
        if velocity is not None:
            scale.append(np.ptp(np.gradient(tail, dt)))
        kwargs["channel_scale"] = np.array(scale)
    return classify_motion(np.column_stack(cols), time_series=time_series, dt=dt, **kwargs)
