"""What one IMU sample stands for: the sensor's response, for the impact onset's fit.

An IMU does not read its signal at an instant.  The default here, and this project's
simulator, is the **interval mean**: each sample is the mean of the signal over the interval
that ends at its stamp (an integrating sensor, or one that averages its internal samples
down to the output rate).  Other units read the **value at the stamp** (``point``: a logger
reading an instantaneous register, most simple simulators), and many MEMS units run the
signal through a **digital low-pass filter** first (a DLPF of bandwidth a fifth to a half of
the output rate, to keep out aliasing).

For the filters this matters little: the response delays every channel alike, and a delay
common to the gyro and the accelerometer moves the reconstructed path in time without
changing it.  For the impact it is the whole story: the onset of the soil's force is
located to a fraction of a sample from how the first samples after contact rise, and that
rise is the force seen through the response.  A step read as point values is a full jump
at the first sample after contact wherever inside the interval the contact fell (so the
samples cannot place it within the interval), and a low-passed step is a smooth rise that
starts at contact but reaches half its height one group delay later.  Fitted as interval
means, both were located too confidently, and the low-passed ones early (measured in the
README, *The IMU's response*).

:class:`SampleResponse` is the response as a datasheet states it (the sampling and the
low-pass's cutoff and order, a Butterworth); :meth:`SampleResponse.onset_weights` the matrix
that :func:`jaxins.impact.impact_onset` applies to the onset models, and
:meth:`SampleResponse.clock_offset` how much later an instant reads in the filters' clock
(the samples read as interval means) than in the signal's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from jaxtyping import Float

__all__ = ["CORRELATED_NOISE", "SAMPLINGS", "SampleResponse", "noise_correlation", "step_noise"]

#: how a sample relates to the signal over its interval (see the module docstring)
SAMPLINGS = ("mean", "point")

#: the lag-one autocorrelation of the noise at rest (:func:`noise_correlation`) above which
#: a record is taken to be low-passed well below its rate: a 2nd-order Butterworth at 0.3 of
#: the rate gives 0.29 on white noise, at 0.25 of it 0.41, at 0.2 0.54; the static
#: ADIS16405 record's 100 Hz accelerometer 0.15-0.17 over 1000 s, 0.19-0.25 over 30 s
CORRELATED_NOISE = 0.35

#: sub-cells per sample interval on which a low-passed onset model is integrated
_CELLS = 16


class SampleResponse(NamedTuple):
    """An IMU's response: what each of its samples is, as a weighting of the signal.

    Attributes:
        sampling: ``"mean"``, the mean over the interval ending at the stamp (default), or
            ``"point"``, the value at the stamp.
        lowpass_hz: the -3 dB cutoff of a Butterworth low-pass the signal passes through
            before it is sampled, Hz; ``inf``: none.
        lowpass_order: that low-pass's order (1 to 4).
    """

    sampling: str = "mean"
    lowpass_hz: float = math.inf
    lowpass_order: int = 2

    def check(self) -> SampleResponse:
        """This response, or ValueError with one sentence naming what cannot be right."""
        if self.sampling not in SAMPLINGS:
            raise ValueError(
                f"the IMU's sampling must be one of {SAMPLINGS}, got {self.sampling!r}"
            )
        if not self.lowpass_hz > 0:
            raise ValueError(
                f"the IMU's low-pass cutoff must be a positive frequency in Hz, got "
                f"{self.lowpass_hz!r}"
            )
        if int(self.lowpass_order) != self.lowpass_order or not 1 <= self.lowpass_order <= 4:
            raise ValueError(
                f"the IMU's low-pass order must be 1, 2, 3 or 4, got {self.lowpass_order!r}"
            )
        return self

    def to_json(self) -> dict[str, object]:
        """``{"sampling", "lowpass_hz" (None: none), "lowpass_order"}``."""
        cutoff = None if math.isinf(self.lowpass_hz) else float(self.lowpass_hz)
        return {
            "sampling": self.sampling,
            "lowpass_hz": cutoff,
            "lowpass_order": self.lowpass_order,
        }

    def describe(self, rate_hz: float | None = None) -> str:
        """How the samples are read, in words: "interval means", "point values", "point
        values of a 2nd-order 20 Hz low-pass (0.2 of the 100 Hz rate)" (the rate's share
        only where ``rate_hz`` is given)."""
        what = "interval means" if self.sampling == "mean" else "point values"
        if math.isinf(self.lowpass_hz):
            return what
        order = {1: "1st", 2: "2nd", 3: "3rd"}.get(int(self.lowpass_order), "4th")
        text = f"{what} of a {order}-order {self.lowpass_hz:g} Hz low-pass"
        if rate_hz is None:
            return text
        return f"{text} ({self.lowpass_hz / rate_hz:.2g} of the {rate_hz:g} Hz rate)"

    @property
    def unresolved_steps(self) -> bool:
        """Point values of an unfiltered signal: a change inside an interval is read at its
        stamp only, so neither where in the interval it fell (the impact onset) nor, for a
        rate, the rotation over the interval is known (:func:`step_noise`)."""
        return self.sampling == "point" and math.isinf(self.lowpass_hz)

    def lowpass_delay(self) -> float:
        """The low-pass's group delay at zero frequency, s (0 without one): the centroid of
        its impulse response, ``Σ -1/p`` over its poles ``p``."""
        if math.isinf(self.lowpass_hz):
            return 0.0
        return float(np.sum(-1.0 / _poles(self)).real)

    def clock_offset(self, dt: float) -> float:
        """How much later an instant reads in the filters' clock than in the signal's, s.

        The filters read every sample as the mean over the interval ending at its stamp,
        centred half an interval ``dt`` before it; the response centres it ``dt / 2``
        (mean) or 0 (point) plus the low-pass's group delay before it.  0 for interval
        means, ``-dt / 2`` for point values."""
        centre = (0.5 * dt if self.sampling == "mean" else 0.0) + self.lowpass_delay()
        return centre - 0.5 * dt

    def onset_weights(
        self, a: Float[np.ndarray, " n"], b: Float[np.ndarray, " n"], start: float
    ) -> tuple[Float[np.ndarray, " m"], Float[np.ndarray, " m"], Float[np.ndarray, "n m"] | None]:
        """Cells on which to integrate a signal that is 0 before ``start``, and each sample's
        weights on its means over them.

        Args:
            a, b: the samples' intervals ``(a, b]`` (``b`` the stamps, s).
            start: the earliest onset (s): the onset models are 0 before it.

        Returns:
            ``(lo, hi, K)``: cells ``(lo, hi]`` and the ``(n, m)`` matrix that takes the
            signal's means over them to the samples, or None where that is the identity: the
            samples' own intervals for interval means; an interval 1e-6 of a sample long at
            each stamp for point values; and with a low-pass, every interval from ``start``
            on cut into 16 cells, ``K[k, m]`` the low-pass's weight on cell ``m`` in sample
            ``k`` (the step response's increments across the cell for a point value, their
            mean over the interval for a mean).
        """
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if math.isinf(self.lowpass_hz):
            if self.sampling == "mean":
                return a, b, None
            return b - 1e-6 * (b - a), b, None
        cut = [np.linspace(x, y, _CELLS + 1)[1:] for x, y in zip(a, b, strict=True) if y > start]
        edges = np.unique(np.concatenate([[start], *cut]))
        edges = edges[edges >= start]
        lo, hi = edges[:-1], edges[1:]
        poles = _poles(self)
        residues = _residues(poles)
        if self.sampling == "point":
            step = _step_response(b[:, None] - lo[None, :], poles, residues)
            weights = step - _step_response(b[:, None] - hi[None, :], poles, residues)
        else:
            width = (b - a)[:, None]

            def mean_step(x):  # mean over (a, b] of the step response at s - x
                ramp = _step_integral(b[:, None] - x[None, :], poles, residues)
                return (ramp - _step_integral(a[:, None] - x[None, :], poles, residues)) / width

            weights = mean_step(lo) - mean_step(hi)
        return lo, hi, weights


def noise_correlation(x: Float[np.ndarray, " n"]) -> float:
    """The lag-one autocorrelation of the noise of samples ``x`` taken at rest: of their
    deviations from a centred running mean over 51 samples (which removes slow motion and a
    bias's wander, and biases white noise's by about -0.02), spikes beyond 8 of their σ left
    out.  About 0 for white noise, towards 1 for noise low-passed below the rate; NaN for
    fewer than 200 samples."""
    x = np.asarray(x, dtype=float)
    if x.shape[0] < 200:
        return math.nan
    kernel = np.ones(51) / 51.0
    d = (x - np.convolve(x, kernel, mode="same"))[25:-25]
    spread = np.std(d)
    if not spread > 0:
        return math.nan
    keep = np.abs(d - np.median(d)) <= 8.0 * spread
    pair = keep[1:] & keep[:-1]
    later, earlier = d[1:][pair], d[:-1][pair]
    if not (np.std(later) > 0 and np.std(earlier) > 0):
        return math.nan
    return float(np.corrcoef(later, earlier)[0, 1])


def step_noise(
    t: Float[np.ndarray, " n"], rate: Float[np.ndarray, "n 3"], sigma: float
) -> Float[np.ndarray, "n 3"]:
    """The rotation-noise density (rad²/s, per axis) for a gyro read as point values.

    Between two point reads ``ω₀`` and ``ω₁`` the rate may have changed anywhere in the
    interval ``dt``: a jump ``Δω`` at an unknown point leaves the rotation over it unknown by
    ``Δω dt / √12`` (the interval means would hold it exactly).  As white noise over the
    step that is a density ``Δω² dt / 12``, with ``Δω²`` less the two reads' noise ``2 σ²``
    (``sigma`` per sample, rad/s; never below 0).  The first sample, with no interval
    before it, gets 0; NaN reads (a gap) count as no change."""
    t = np.asarray(t, dtype=float)
    rate = np.asarray(rate, dtype=float)
    dt = np.diff(t, prepend=t[:1])[:, None]
    change = np.diff(rate, axis=0, prepend=rate[:1])
    excess = np.nan_to_num(np.maximum(change * change - 2.0 * sigma**2, 0.0))
    return excess * dt / 12.0


def _poles(response: SampleResponse) -> np.ndarray:
    """The Butterworth's poles, rad/s: ``ωc exp(iπ(2k + N - 1) / 2N)``, ``k = 1..N``."""
    order = int(response.lowpass_order)
    k = np.arange(1, order + 1)
    return 2 * np.pi * response.lowpass_hz * np.exp(1j * np.pi * (2 * k + order - 1) / (2 * order))


def _residues(poles: np.ndarray) -> np.ndarray:
    """Residues of ``H(s) = Π(-p) / Π(s - p)`` (unit gain at DC) at its simple poles."""
    gain = np.prod(-poles)
    others = [np.delete(poles, i) for i in range(poles.shape[0])]
    return np.array([gain / np.prod(p - rest) for p, rest in zip(poles, others, strict=True)])


def _step_response(t: np.ndarray, poles: np.ndarray, residues: np.ndarray) -> np.ndarray:
    """``W(t) = Σ r (e^{pt} - 1) / p`` for ``t > 0``, 0 before: the response to a unit
    step at 0 (rising to 1)."""
    u = np.maximum(t, 0.0)[..., None]
    w = np.sum(residues * np.expm1(poles * u) / poles, axis=-1).real
    return np.where(t > 0, w, 0.0)


def _step_integral(t: np.ndarray, poles: np.ndarray, residues: np.ndarray) -> np.ndarray:
    """``∫_0^t W = Σ r ((e^{pt} - 1) / p² - t / p)`` for ``t > 0``, 0 before."""
    u = np.maximum(t, 0.0)[..., None]
    w = np.sum(residues * (np.expm1(poles * u) / poles**2 - u / poles), axis=-1).real
    return np.where(t > 0, w, 0.0)
