"""Real data: x-io's foot-mounted closed-loop walk through ``jaxins track --stances``.

The foot ends where it started (PROVENANCE of ``../shared/data/real/motion/
xio_gait_short_walk``), so the closure error ``|p_end - p_start|`` of the reconstruction is a
real accuracy figure.  Skipped where ``../shared`` is absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _scripts import load_experiment

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "real" / "motion" / "xio_gait_short_walk"
CSV = DATA / "short_walk.csv"


@pytest.fixture(scope="module")
def walk():
    if not CSV.is_file():
        pytest.skip(f"{CSV} is absent")
    xw = load_experiment("xio_walk")
    record = xw.load_walk(CSV)
    return xw, record, xw.run_walk(record)


def test_record_is_read_with_its_repeated_stamps(walk):
    _, record, _ = walk
    assert record.n == 16539
    assert int(np.sum(np.diff(record.t) == 0)) == 205
    rest = slice(0, 400)
    # °/s and g converted: at rest |f| is one g and the gyro reads its bias (well under 1 °/s)
    assert abs(np.linalg.norm(record.accel[rest], axis=1).mean() - 9.80665) < 0.02
    assert np.all(np.abs(np.degrees(record.gyro[rest].mean(0))) < 1.0)


def test_closure_of_the_loop_with_the_track_defaults(walk):
    """``jaxins track --stances`` with its defaults (RTS-smoothed): closure 0.234 m measured
    (the issue's target 0.2 m is not met; x-io's own 0.082 m), over a path of about 25 m."""
    _, _, result = walk
    closure = float(np.linalg.norm(result.closure))
    assert closure < 0.3, f"closure {closure:.3f} m"
    # the estimate walked the loop: about 25 m (README), not a collapsed or runaway path
    assert 20.0 < result.distance < 30.0
    extent = np.ptp(result.position[:, :2], axis=0)
    assert np.all(extent > 3.0)


def test_stances_match_the_strides_and_the_rests(walk):
    xw, record, result = walk
    # x-io's detector finds 17 moving periods: its 16 strides, and 60 ms at the start while
    # its AHRS converges from the identity attitude; the same strides, to a few samples
    assert len(xw.XIO_PERIODS) == xw.XIO_MOVING_PERIODS
    assert result.strides == len(xw.XIO_STRIDES) == 16
    assert xw.stride_offset(record, result) < 0.02
    # the foot rests at both ends, over 10 s at the start
    spans = xw.rest_mod.intervals(result.stance)
    assert result.stance[0] and result.stance[-1]
    assert record.t[spans[0][1] - 1] - record.t[spans[0][0]] > 10.0
    # every stance of the walk lasts between 0.1 and 0.5 s (a split or merged stance would not)
    walking = [record.t[b - 1] - record.t[a] for a, b in spans if a > 0 and b < record.n]
    assert len(walking) == result.strides - 1
    assert all(0.1 < d < 0.5 for d in walking)


@pytest.mark.parametrize(
    ("extra", "closure"),
    [([], 0.2), (["--accel-scale-noise", "0"], 0.23)],
)
def test_jaxins_track_with_stances_closes_the_walk(tmp_path, capsys, extra, closure):
    """The same walk through the command line, not a script: ``jaxins track --stances
    --no-smooth`` (x-io's stance detector on the navigation-frame acceleration after a first
    forward pass, the track defaults otherwise); 16 moving periods, as the experiment finds.
    Measured: closure 0.189 m with the defaults (the issue's target 0.2 m; x-io's own
    0.082 m; 0.234 m with ``--gyro-scale-noise 0``, which gave 0.198 m before the
    accelerometer's allowance: a few centimetres either way from one option).  The end
    point's σ holds the closure: the translation block's velocity noise grows with the
    specific force (``--accel-scale-noise``, the attitude's tilt error turning ``f``).
    With the accelerometer's noise at rest alone (``--accel-scale-noise 0``) the closure is
    0.221 m and the σ is withheld: the zero-velocity updates' NIS is 4.6 per degree of
    freedom, so the open-loop block would claim 13 mm."""
    if not CSV.is_file():
        pytest.skip(f"{CSV} is absent")
    from jaxins.cli import main

    xw = load_experiment("xio_walk")
    columns = [f"--column={k}={v}" for k, v in xw.XIO_COLUMNS.items()]
    argv = ["track", str(CSV), *columns, "--gyro-units", "deg/s", "--accel-units", "g"]
    argv += ["--stances", "--no-smooth", "--no-figures", "--json", "--out", str(tmp_path)]
    assert main(argv + extra) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["closure_m"] < closure
    assert doc["moving_periods"] == 16
    sigma = doc["final_position_sigma_m"]
    if "--accel-scale-noise" in extra:
        assert sigma == [None, None, None]
        assert "the position's σ is not given" in captured.err
        return
    # the closure is the end point's error (the start is the origin, σ 1 cm): within the 99 %
    # radius of its 3-D Gaussian (3.37 σ), and not hidden under a σ many times too large
    radius = float(np.sqrt(np.mean(np.square(sigma))))
    assert doc["closure_m"] < 3.37 * radius
    assert doc["closure_m"] > 0.5 * radius


def test_xio_integration_recovers_a_known_stride():
    """x-io's translation on an exact record (level, at rest, 0.5 s of constant acceleration
    along x and 0.5 s of the same deceleration, at rest again): the foot moves
    ``a t²`` = 0.5 m; with the accelerometer read late, the closure moves."""
    from jaxins.record import ImuRecord

    xw = load_experiment("xio_walk")
    rate, a = 400.0, 2.0
    t = np.arange(int(3 * rate)) / rate
    ax = np.where((t > 1.0) & (t <= 1.5), a, 0.0) - np.where((t > 1.5) & (t <= 2.0), a, 0.0)
    accel = np.stack([ax, np.zeros_like(t), np.full_like(t, 9.80665)], axis=1)
    record = ImuRecord(t=t, gyro=np.zeros_like(accel), accel=accel)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    stance = (t <= 1.0) | (t > 2.0)
    closure = xw.xio_integration(record, q, stance)
    np.testing.assert_allclose(closure, [a * 0.5**2, 0.0, 0.0], atol=0.01)
    late = xw.xio_integration(record, q, stance, accel_delay=0.1)
    assert abs(late[0] - closure[0]) > 0.05
