"""Monte Carlo accuracy of the reconstruction on randomised simulated launches.

:func:`run_montecarlo` draws ``N`` launches (:func:`jaxins.simulate.sample_launch_config`:
impact speed, drop height, pile, soil, final tilt, spin, wobble; and
:func:`jaxins.simulate.sample_sensor_config`: biases and noise of a lab-calibrated unit —
accelerometer bias up to 5 mg and gyro bias up to 0.5 °/s per axis by default), simulates
them, finds each one's events and priors (:func:`jaxins.reconstruct.prepare`), and runs the
reconstruction core on all of them at once: :func:`jax.vmap` over batches of records of one
length, spread over all JAX devices with :mod:`jax.sharding` when there are several.
:func:`error_statistics` reduces the errors: median and 95th percentile of ``|error|`` and
the fraction of launches whose error lies within the reported 1σ and 2σ.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from jaxins import quaternion as quat
from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.sampling import SampleResponse

__all__ = [
    "COMPARED",
    "COVERAGE_2SIGMA",
    "GROUPED",
    "TARGETS",
    "MonteCarloResult",
    "coverage_se",
    "draw_launches",
    "error_statistics",
    "format_table",
    "markdown_cell",
    "reconstruct_batch",
    "reconstruct_draws",
    "report",
    "run_montecarlo",
    "save_error_figure",
    "summarise",
    "write_launches",
]

#: quantity -> truth attribute of :class:`jaxins.simulate.LaunchTruth`
COMPARED = {
    "final_inclination_deg": "final_inclination_deg",
    "tilt_azimuth_deg": "tilt_azimuth_deg",
    "final_depth_m": "final_depth_m",
    "impact_depth_m": "impact_depth_m",
    "penetration_m": "penetration_m",
    "impact_speed_m_s": "impact_speed_m_s",
    "peak_deceleration_g": "peak_deceleration_g",
    "release_time_s": "release_time",
    "impact_time_s": "impact_time",
    "stop_time_s": "stop_time",
}

#: quantities broken down by onset shape and by IMU rate
GROUPED = ("penetration_m", "impact_speed_m_s", "final_inclination_deg", "final_depth_m")


def error_statistics(
    errors: Float[ArrayLike, " n"], sigmas: Float[ArrayLike, " n"] | None = None
) -> dict[str, float | int | None]:
    """Statistics of the errors of one quantity over launches (NaN entries are left out).

    Returns ``n`` (launches counted), ``median_abs`` and ``p95_abs`` (median and 95th
    percentile of ``|error|``, linear interpolation between order statistics), ``rms``,
    ``mean`` and, with ``sigmas``, ``within_1sigma`` and ``within_2sigma``: the fraction of
    launches with ``|error| <= k σ`` (counted where both the error and σ are finite), the
    latter's binomial standard error at 95 % (``within_2sigma_se``, :func:`coverage_se`),
    and ``z_rms``, the RMS of error / σ (1 where the σ is honest).
    """
    e = np.asarray(errors, dtype=float)
    ok = np.isfinite(e)
    out: dict[str, float | int | None] = {"n": int(ok.sum())}
    if not ok.any():
        out.update(median_abs=None, p95_abs=None, rms=None, mean=None)
    else:
        a = np.abs(e[ok])
        out.update(
            median_abs=float(np.median(a)),
            p95_abs=float(np.percentile(a, 95)),
            rms=float(np.sqrt(np.mean(a * a))),
            mean=float(np.mean(e[ok])),
        )
    if sigmas is not None:
        s = np.asarray(sigmas, dtype=float)
        both = ok & np.isfinite(s)
        for k in (1, 2):
            key = f"within_{k}sigma"
            out[key] = float(np.mean(np.abs(e[both]) <= k * s[both])) if both.any() else None
        out["within_2sigma_se"] = coverage_se(int(both.sum()))
        out["z_rms"] = float(np.sqrt(np.mean(np.square(e[both] / s[both])))) if both.any() else None
    return out


def coverage_se(n: int, nominal: float = 0.95) -> float | None:
    """The binomial standard error of an interval's coverage over ``n`` launches at its
    ``nominal`` rate, ``√(p (1 − p) / n)``: how far the observed rate of an honest interval
    strays (a rate more than two of these from ``nominal`` says the σ is not honest).  None
    for no launches."""
    return math.sqrt(nominal * (1.0 - nominal) / n) if n else None


def draw_launches(
    n: int,
    *,
    seed: int = 0,
    launch_options: Mapping[str, Any] | None = None,
    sensor_options: Mapping[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    max_tries: int = 3,
) -> list[tuple[int, Any, Any]]:
    """Simulate ``n`` randomised launches: ``[(draw_seed, record, truth), ...]``.

    Launch ``i`` uses draw seed ``seed * 1_000_003 + i`` for its configuration and its noise
    (a draw whose pile does not stop within the record is replaced by the next seed,
    ``max_tries`` times).  ``launch_options``/``sensor_options`` are passed to
    :func:`jaxins.simulate.sample_launch_config` / :func:`~jaxins.simulate.sample_sensor_config`
    (ranges and overrides).
    """
    if n < 1:
        raise ValueError(f"the number of launches must be at least 1, got {n}")
    out = []
    say = progress or (lambda _m: None)
    for i in range(n):
        draw = seed * 1_000_003 + i
        for attempt in range(max_tries):
            rng = np.random.default_rng([draw, attempt])
            launch = sim.sample_launch_config(rng, **dict(launch_options or {}))
            sensor = sim.sample_sensor_config(rng, **dict(sensor_options or {}))
            try:
                record, truth = sim.simulate_launch(draw * 7 + attempt, launch, sensor)
            except ValueError:
                continue
            out.append((draw, record, truth))
            break
        else:
            raise ValueError(f"launch {i} could not be simulated in {max_tries} draws")
        if (i + 1) % 10 == 0 or i + 1 == n:
            say(f"simulated {i + 1} of {n} launches")
    return out


#: the key of a batched summary that says the launch's filters broke down
#: (:func:`jaxins.reconstruct.unhealthy_samples`): ``jaxins reconstruct`` would refuse it
UNHEALTHY = "unhealthy"
#: the note of such a launch, whose results are then not counted
REFUSED_NOTE = (
    "The filters' states became non-finite or a covariance broke down, so jaxins "
    "reconstruct would refuse this record; it is left out of the statistics."
)


@partial(jax.jit, static_argnames=("smoothed", "subtract_bias", "long_axis"))
def _batched(attitude, translation, inputs, extra, *, smoothed, subtract_bias, long_axis):
    def one(a, t, i, e):
        core = rc.reconstruct_core(a, t, i, smoothed=smoothed, subtract_bias=subtract_bias)
        nonfinite, negative = rc.unhealthy_samples(core)
        summary = rc.summarize_core(core, i, *e, long_axis=long_axis)
        return {**summary, UNHEALTHY: jnp.any(nonfinite | negative)}

    return jax.vmap(one)(attitude, translation, inputs, extra)


def _stack(trees: Sequence[Any]) -> Any:
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)


def reconstruct_batch(
    prepared: Sequence[rc.Prepared],
    *,
    batch_size: int = 8,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, np.ndarray]]:
    """:func:`jaxins.reconstruct.summarize_core` of each prepared record, computed batched.

    Records are grouped by length and long axis and run ``batch_size`` at a time through
    one jit-compiled ``vmap`` of the core (the last batch of a group is padded with copies
    of its last record, whose results are dropped).  With several JAX devices each batch is
    sharded over them along the batch axis (``batch_size`` is rounded up to a multiple of
    the device count).  All records must share the settings of the first one but for the
    long axis.  Runs in float64 only: the batch keeps no covariances to check, so float32
    is refused with one sentence rather than summarised unseen.
    """
    from jaxins.precision import float64_enabled

    if not float64_enabled():
        raise ValueError(
            "the Monte Carlo runs in float64 only, and JAX runs in float32 here: call "
            "jaxins.enable_float64() (the command line does unless JAXINS_X64=0)"
        )
    if not prepared:
        return []
    s = prepared[0].settings
    subtract = s.subtract_accel_bias and s.accel_bias_states
    devices = jax.devices()
    n_dev = len(devices)
    size = max(1, batch_size)
    size = int(math.ceil(size / n_dev) * n_dev)
    sharding = None
    if n_dev > 1:
        mesh = jax.sharding.Mesh(np.array(devices), ("batch",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    say = progress or (lambda _m: None)
    results: list[dict[str, np.ndarray] | None] = [None] * len(prepared)
    groups: dict[tuple[int, str], list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault((p.record.n, p.settings.long_axis), []).append(i)
    done = 0
    for (_length, long_axis), members in sorted(groups.items()):
        for start in range(0, len(members), size):
            chunk = members[start : start + size]
            padded = chunk + [chunk[-1]] * (size - len(chunk))
            batch = [prepared[i] for i in padded]
            args = (
                _stack([p.attitude for p in batch]),
                _stack([p.translation for p in batch]),
                _stack([p.inputs for p in batch]),
                _stack([p.summary_args() for p in batch]),
            )
            if sharding is not None:
                args = jax.device_put(args, sharding)
            out = _batched(*args, smoothed=s.smoothed, subtract_bias=subtract, long_axis=long_axis)
            out = {k: np.asarray(v) for k, v in out.items()}
            for j, i in enumerate(chunk):
                results[i] = {k: v[j] for k, v in out.items()}
            done += len(chunk)
            say(f"reconstructed {done} of {len(prepared)} launches")
    return results  # type: ignore[return-value]


def _heading_offset(q_true: np.ndarray, q_est: np.ndarray) -> float:
    """Rotation about the vertical (rad) from the estimate's navigation frame to the truth's:
    the yaw of ``q_true ⊗ q_est*`` (both at the first sample)."""
    d = np.asarray(quat.multiply(q_true, quat.conjugate(q_est)))
    return 2.0 * math.atan2(d[3], d[0])


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-launch truth, estimates and σ, and the error statistics.

    Attributes:
        draws: the draw seed of each launch.
        truth, estimate, sigma: quantity -> array over launches (NaN where not estimated).
            The truth's tilt azimuth is expressed in the estimate's navigation frame (whose
            x axis is the pile's x axis at the start, :func:`jaxins.attitude.level_heading`).
        statistics: quantity -> :func:`error_statistics`.
        settings: the reconstruction settings.
        notes: per launch, the sentences of what could not be estimated.
        timing: seconds spent simulating, preparing and reconstructing.
        onset: per launch, the simulated soil-force onset (:data:`jaxins.simulate.SOIL_ONSETS`).
        rate_hz: per launch, the IMU rate.
        long_axis: per launch, the IMU's mounting (the body axis along the pile).
    """

    draws: np.ndarray
    truth: dict[str, np.ndarray]
    estimate: dict[str, np.ndarray]
    sigma: dict[str, np.ndarray]
    statistics: dict[str, dict[str, Any]]
    settings: rc.ReconstructSettings
    notes: list[tuple[str, ...]] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)
    onset: np.ndarray = field(default_factory=lambda: np.array([], dtype=object))
    rate_hz: np.ndarray = field(default_factory=lambda: np.array([]))
    long_axis: np.ndarray = field(default_factory=lambda: np.array([], dtype=object))

    def grouped(self, by: str, keys: Sequence[str] = GROUPED) -> dict[str, dict[str, Any]]:
        """:func:`error_statistics` of ``keys`` per value of ``by`` (``"onset"``,
        ``"rate_hz"`` or ``"long_axis"``)."""
        labels = {"onset": self.onset, "rate_hz": self.rate_hz, "long_axis": self.long_axis}[by]
        out: dict[str, dict[str, Any]] = {}
        for label in sorted(set(labels.tolist()), key=str):
            mask = labels == label
            name = f"{label:g}" if by == "rate_hz" else str(label)
            out[name] = {
                key: error_statistics(self.errors(key)[mask], self.sigma[key][mask]) for key in keys
            }
        return out

    @property
    def refused(self) -> int:
        """Launches whose filters broke down (:data:`REFUSED_NOTE`), left out of every
        statistic."""
        return sum(1 for notes in self.notes if REFUSED_NOTE in notes)

    def errors(self, key: str) -> np.ndarray:
        """Estimate minus truth over launches (azimuth wrapped to ±180°)."""
        return _error(key, self.estimate[key], self.truth[key])

    def z_rms(self, key: str, mask: np.ndarray | None = None) -> float:
        """The RMS of error / σ of ``key`` over the launches of ``mask`` (default all) where
        both are finite: 1 where the σ is honest."""
        mask = slice(None) if mask is None else mask
        z_rms = error_statistics(self.errors(key)[mask], self.sigma[key][mask])["z_rms"]
        return math.nan if z_rms is None else z_rms


def _error(key: str, estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    e = estimate - truth
    if key == "tilt_azimuth_deg":
        e = (e + 180.0) % 360.0 - 180.0
    return e


def summarise(
    draws: Sequence[tuple[int, Any, Any]],
    prepared: Sequence[rc.Prepared],
    summaries: Sequence[dict[str, np.ndarray]],
    settings: rc.ReconstructSettings,
    timing: dict[str, float] | None = None,
) -> MonteCarloResult:
    """Compare batched results with the truths and reduce the errors."""
    truth = {k: np.full(len(draws), np.nan) for k in COMPARED}
    estimate = {k: np.full(len(draws), np.nan) for k in COMPARED}
    sigma = {k: np.full(len(draws), np.nan) for k in COMPARED}
    notes = []
    for i, ((_, _, tr), prep, summary) in enumerate(zip(draws, prepared, summaries, strict=True)):
        summary = dict(summary)
        refused = bool(summary.pop(UNHEALTHY, False))
        values, sig, why = rc.results_from_summary(prep, summary)
        if refused:
            values, sig, why = {}, {}, [REFUSED_NOTE]
        notes.append(tuple(why))
        for key, attr in COMPARED.items():
            truth[key][i] = float(getattr(tr, attr))
            if values.get(key) is not None:
                estimate[key][i] = values[key]
            if sig.get(key) is not None:
                sigma[key][i] = sig[key]
        offset = math.degrees(_heading_offset(tr.q[0], np.asarray(summary["start_quaternion"])))
        truth["tilt_azimuth_deg"][i] = (truth["tilt_azimuth_deg"][i] - offset) % 360.0
    stats = {
        key: error_statistics(_error(key, estimate[key], truth[key]), sigma[key])
        for key in COMPARED
    }
    return MonteCarloResult(
        draws=np.array([d for d, _, _ in draws]),
        truth=truth,
        estimate=estimate,
        sigma=sigma,
        statistics=stats,
        settings=settings,
        notes=notes,
        timing=dict(timing or {}),
        onset=np.array([tr.config.get("soil_onset", "ramp") for _, _, tr in draws], dtype=object),
        rate_hz=np.array([tr.imu_rate_hz for _, _, tr in draws], dtype=float),
        long_axis=np.array([tr.long_axis for _, _, tr in draws], dtype=object),
    )


def run_montecarlo(
    n: int,
    *,
    seed: int = 0,
    settings: rc.ReconstructSettings | None = None,
    batch_size: int = 8,
    launch_options: Mapping[str, Any] | None = None,
    sensor_options: Mapping[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
) -> MonteCarloResult:
    """Simulate ``n`` randomised launches, reconstruct them batched, compare with the truth.

    Args:
        n: number of launches.
        seed: seed of the draws.
        settings: reconstruction settings (default :class:`jaxins.reconstruct.ReconstructSettings`);
            each launch is reconstructed with its own simulated long axis instead of theirs
            (``launch_options={"long_axes": ...}`` draws the mounting).
        batch_size: launches per vmapped batch.
        launch_options, sensor_options: ranges/overrides for the samplers (see
            :func:`draw_launches`).
        progress: called with a short sentence as the work advances.

    Returns:
        A :class:`MonteCarloResult`.
    """
    import time

    s = rc.ReconstructSettings() if settings is None else settings
    clock = time.perf_counter()
    draws = draw_launches(
        n,
        seed=seed,
        launch_options=launch_options,
        sensor_options=sensor_options,
        progress=progress,
    )
    simulate = time.perf_counter() - clock
    result, _ = reconstruct_draws(draws, s, batch_size=batch_size, progress=progress)
    return replace(result, timing={"simulate": simulate, **result.timing})


def reconstruct_draws(
    draws: Sequence[tuple[int, Any, Any]],
    settings: rc.ReconstructSettings | None = None,
    *,
    batch_size: int = 8,
    progress: Callable[[str], None] | None = None,
) -> tuple[MonteCarloResult, list[rc.Prepared]]:
    """Reconstruct drawn launches (:func:`draw_launches`'s, or theirs with an altered record),
    each with its own mounting (the simulator's long axis instead of the ``settings``'),
    batched, and compare them with the truth; also returns the prepared problems (their
    noise levels, events, notes)."""
    import time

    s = rc.ReconstructSettings() if settings is None else settings
    clock = time.perf_counter()
    prepared = [
        rc.prepare(record, replace(s, long_axis=truth.long_axis)) for _, record, truth in draws
    ]
    timing = {"prepare": time.perf_counter() - clock}
    clock = time.perf_counter()
    summaries = reconstruct_batch(prepared, batch_size=batch_size, progress=progress)
    timing["reconstruct"] = time.perf_counter() - clock
    return summarise(draws, prepared, summaries, s, timing), prepared


def markdown_cell(statistics: Mapping[str, Any]) -> str:
    """One quantity's :func:`error_statistics` as a Markdown table cell: mean error \\| p95
    \\|error\\| \\| % within 2σ ± its binomial standard error at 95 % \\| RMS of error/σ."""
    st = statistics
    return (
        f"{st['mean']:+.3f} \\| {st['p95_abs']:.3f} \\| {100 * st['within_2sigma']:.0f} ± "
        f"{100 * st['within_2sigma_se']:.0f} % \\| {st['z_rms']:.2f}"
    )


#: the issue's accuracy targets: 95th percentile of |error| (units of the quantity), and the
#: range the 2σ coverage should fall in (on N >= 50 launches with the default ranges)
TARGETS = {"final_inclination_deg": 0.3, "final_depth_m": 0.2, "penetration_m": 0.5}
COVERAGE_2SIGMA = (0.90, 0.98)
TARGET_N = 50


def report(result: MonteCarloResult) -> dict[str, Any]:
    """A JSON-ready summary: ``n``, ``statistics``, the ``targets`` with what was measured
    against them, the settings and the timing."""
    n = len(result.draws)
    targets = {}
    for key, bound in TARGETS.items():
        st = result.statistics[key]
        cover = st.get("within_2sigma")
        targets[key] = {
            "p95_abs": st["p95_abs"],
            "p95_target": bound,
            "p95_met": st["p95_abs"] is not None and st["p95_abs"] <= bound,
            "within_2sigma": cover,
            "within_2sigma_target": list(COVERAGE_2SIGMA),
            "within_2sigma_met": cover is not None
            and COVERAGE_2SIGMA[0] <= cover <= COVERAGE_2SIGMA[1],
        }
    s = result.settings
    return {
        "n": n,
        "enough_launches_for_targets": n >= TARGET_N,
        "statistics": result.statistics,
        "targets": targets,
        "settings": {
            "smoothed": s.smoothed,
            "accel_bias_states": s.accel_bias_states,
            "subtract_accel_bias": s.subtract_accel_bias,
            "gravity_in_motion": s.gravity_in_motion,
            "imu_response": s.imu_response.to_json(),  # as the launches were reconstructed
        },
        "by_onset": result.grouped("onset"),
        "by_rate_hz": result.grouped("rate_hz"),
        "by_long_axis": result.grouped("long_axis"),
        "not_estimated": sum(1 for notes in result.notes if notes),
        "refused": result.refused,
        "timing_s": result.timing,
    }


def format_table(result: MonteCarloResult) -> str:
    """The statistics as a plain-text table."""
    units = {
        "final_inclination_deg": "deg",
        "tilt_azimuth_deg": "deg",
        "final_depth_m": "m",
        "impact_depth_m": "m",
        "penetration_m": "m",
        "impact_speed_m_s": "m/s",
        "peak_deceleration_g": "g",
        "release_time_s": "s",
        "impact_time_s": "s",
        "stop_time_s": "s",
    }

    def num(x: Any) -> str:
        return "    -" if x is None else f"{x:9.4g}"

    n = len(result.draws)
    read = result.settings.imu_response
    lines = [
        f"{n} launches ({'smoothed' if result.settings.smoothed else 'filtered'}, "
        f"{'10' if result.settings.accel_bias_states else '7'}-state attitude block"
        + ("" if read == SampleResponse() else f", the IMU read as {read.describe()}")
        + ")",
        f"{'quantity':24s} {'unit':4s} {'n':>4s} {'median|e|':>9s} {'p95|e|':>9s} "
        f"{'mean e':>9s} {'in 1σ':>6s} {'in 2σ':>6s}",
    ]
    for key, st in result.statistics.items():
        w1 = "     -" if st.get("within_1sigma") is None else f"{st['within_1sigma']:6.2f}"
        w2 = "     -" if st.get("within_2sigma") is None else f"{st['within_2sigma']:6.2f}"
        lines.append(
            f"{key:24s} {units[key]:4s} {st['n']:4d} {num(st['median_abs'])} "
            f"{num(st['p95_abs'])} {num(st['mean'])} {w1} {w2}"
        )
    lines.append("targets (N >= 50): p95 |error| and 2σ coverage in 90-98 %")
    for key, t in report(result)["targets"].items():
        p95 = "n/a" if t["p95_abs"] is None else f"{t['p95_abs']:.3g}"
        cover = "n/a" if t["within_2sigma"] is None else f"{100 * t['within_2sigma']:.1f} %"
        lines.append(
            f"  {key}: p95 {p95} (target {t['p95_target']:g}: "
            f"{'met' if t['p95_met'] else 'NOT met'}), 2σ coverage {cover} "
            f"({'met' if t['within_2sigma_met'] else 'NOT met'})"
        )
    if n < TARGET_N:
        lines.append(f"  (only {n} launches: the targets are stated for N >= {TARGET_N})")
    if result.refused:
        lines.append(
            f"{result.refused} of {n} launches refused and left out: their filters broke "
            "down (jaxins reconstruct refuses such a record; report it to the developers)"
        )
    lines += _group_lines(result)
    return "\n".join(lines) + "\n"


def _group_lines(result: MonteCarloResult) -> list[str]:
    """Penetration and impact speed per onset shape and per IMU rate (2σ coverage ± its
    binomial standard error)."""
    lines = []
    by_group = {by: result.grouped(by) for by in ("onset", "rate_hz", "long_axis")}
    if len(by_group["long_axis"]) < 2:
        del by_group["long_axis"]  # one mounting: its line would repeat the whole
    if all(len(groups) < 2 for groups in by_group.values()):
        del by_group["rate_hz"]  # one onset at one rate: the rate's line would repeat it
    titles = {"onset": "soil-force onset", "rate_hz": "IMU rate (Hz)", "long_axis": "long axis"}
    for by, groups in by_group.items():
        title = titles[by]
        lines.append(
            f"by {title}: n, mean e, p95 |e| and in-2σ (± binomial SE) of penetration (m) "
            "and impact speed (m/s)"
        )
        for label, group in groups.items():
            cells = []
            for key in ("penetration_m", "impact_speed_m_s"):
                st = group[key]
                if st["mean"] is None:
                    cells.append("-")
                    continue
                w2 = st.get("within_2sigma")
                se = st.get("within_2sigma_se")
                cover = "-" if w2 is None else f"{100 * w2:.0f} ± {100 * se:.0f} %"
                cells.append(f"{st['mean']:+.3f} {st['p95_abs']:.3f} {cover}")
            lines.append(
                f"  {label:10s} n={group['penetration_m']['n']:3d}  " + "  |  ".join(cells)
            )
    return lines


def write_launches(path: str, result: MonteCarloResult) -> None:
    """One row per launch: draw seed, soil-force onset, IMU rate (Hz) and mounting, then
    truth, estimate and σ of each quantity."""
    names = ["draw", "onset", "rate_hz", "long_axis"]
    for key in COMPARED:
        names += [f"{key}_true", f"{key}_est", f"{key}_sigma"]
    cols = []
    for key in COMPARED:
        cols += [result.truth[key], result.estimate[key], result.sigma[key]]
    data = np.column_stack(cols)
    n = len(result.draws)
    labels = zip(
        result.draws,
        result.onset if len(result.onset) == n else [""] * n,
        result.rate_hz if len(result.rate_hz) == n else [math.nan] * n,
        result.long_axis if len(result.long_axis) == n else [""] * n,
        strict=True,
    )
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(names) + "\n")
        for (draw, onset, rate, axis), row in zip(labels, data, strict=True):
            cells = [str(int(draw)), str(onset), "" if not np.isfinite(rate) else f"{rate:g}"]
            cells += [str(axis)]
            cells += ["" if not np.isfinite(v) else f"{v:.10g}" for v in row]
            handle.write(",".join(cells) + "\n")


def _name_and_unit(key: str) -> tuple[str, str]:
    """``"final_depth_m"`` -> ``("final depth", "m")``."""
    head, _, unit = key.rpartition("_")
    return head.replace("_", " "), {"deg": "°", "m": "m", "s": "s"}.get(unit, unit)


def save_error_figure(result: MonteCarloResult, path: str, *, dpi: int = 110) -> None:
    """Histograms of the normalised errors ``e / σ`` (with the unit normal) and the
    empirical distribution of ``|e|`` (with the target) of the three target quantities."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6), layout="tight")
    axes = fig.subplots(2, 3)
    grid = np.linspace(-4, 4, 200)
    for j, (key, bound) in enumerate(TARGETS.items()):
        e = result.errors(key)
        s = result.sigma[key]
        ok = np.isfinite(e) & np.isfinite(s)
        ax = axes[0, j]
        ax.hist(np.clip(e[ok] / s[ok], -5, 5), bins=21, range=(-5, 5), density=True, alpha=0.6)
        ax.plot(grid, np.exp(-0.5 * grid**2) / math.sqrt(2 * math.pi), "k", lw=1)
        name, unit = _name_and_unit(key)
        ax.set_title(f"{name}: error / σ")
        ax.set_xlabel("error / reported σ (1)")
        ax.set_ylabel("density (1)")
        ax = axes[1, j]
        a = np.sort(np.abs(e[np.isfinite(e)]))
        ax.step(a, np.arange(1, a.size + 1) / max(a.size, 1), where="post")
        ax.axvline(bound, color="tab:red", ls="--", lw=1, label=f"target p95 {bound:g}")
        ax.axhline(0.95, color="0.5", ls=":", lw=1)
        ax.set_xlabel(f"|error| of the {name} ({unit})")
        ax.set_ylabel("fraction of launches (1)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Monte Carlo over {len(result.errors(next(iter(TARGETS))))} simulated launches: "
        "normalised errors (black: the unit normal) and |error| against the target",
        fontsize=10,
    )
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
