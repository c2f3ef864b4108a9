"""Physical consistency checks (:mod:`jaxins.consistency`): genuine launches over the onset
and rate families pass with margin; each unit or sign mistake fails the check that sees it,
with a sentence naming the fix; ``reconstruct`` refuses, or marks the result not
trustworthy when told to accept."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from jaxins import consistency as cons
from jaxins import events as ev_mod
from jaxins import simulate as sim
from jaxins.reconstruct import ReconstructSettings, reconstruct

G = 9.80665
BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)


def launch(seed: int, onset: str, rate: float, spin_deg_s: float | None = None, **overrides):
    rng = np.random.default_rng(seed)
    extra = {} if spin_deg_s is None else {"spin_rate_deg_s": spin_deg_s}
    config = sim.sample_launch_config(rng, base=BASE, soil_onsets=(onset,), **extra, **overrides)
    sensor = sim.sample_sensor_config(rng, imu_rates_hz=(rate,))
    return sim.simulate_launch(seed, config, sensor)


def findings(record) -> dict[str, cons.Finding]:
    ev = ev_mod.detect_events(record.t, record.gyro, record.accel, long_axis="z", g=G)
    return {f.check: f for f in cons.check_launch(record, ev, g=G)}


@pytest.fixture(scope="module")
def genuine():
    cases = [("step", 50.0), ("cone", 250.0), ("ramp", 100.0), ("step_ramp", 200.0)]
    return [launch(40 + i, onset, rate)[0] for i, (onset, rate) in enumerate(cases)]


def test_genuine_launches_pass_with_margin(genuine):
    for record in genuine:
        found = findings(record)
        assert set(found) == {cons.GRAVITY, cons.DEPTH, cons.SPEED}
        for f in found.values():
            assert f.passed, f.message
            assert f.measured < 0.5 * f.allowed, f


@pytest.mark.parametrize(
    ("corrupt", "check", "words"),
    [
        (lambda r: replace(r, depth=-r.depth), cons.DEPTH, "wrong sign"),
        (lambda r: replace(r, depth=r.depth / 0.3048), cons.DEPTH, "feet"),
        (lambda r: replace(r, depth=r.depth / 1000), cons.DEPTH, "--pressure-units kPa"),
        (lambda r: replace(r, depth=r.depth / 1e4), cons.DEPTH, "--pressure-units dbar"),
        (lambda r: replace(r, t=r.t * 1000), cons.SPEED, "--time-units ms"),
    ],
)
def test_each_mistake_fails_its_check(genuine, corrupt, check, words):
    for record in genuine[:2]:
        f = findings(corrupt(record))[check]
        assert not f.passed
        assert words in f.message
        assert f.measured > 2 * f.allowed


def test_gyro_in_degrees_fails_the_gravity_check():
    # a spinning launch: the gyro's °/s read as rad/s turns the gravity direction far off
    record, _ = launch(3, "ramp", 100.0, spin_deg_s=30.0)
    assert findings(record)[cons.GRAVITY].passed
    wrong = findings(replace(record, gyro=np.degrees(record.gyro)))[cons.GRAVITY]
    assert not wrong.passed
    assert "--gyro-units deg/s" in wrong.message


def test_a_gyro_too_small_passes_with_a_note(genuine):
    """A gyro in rad/s read as °/s (57 times too small) turns the gravity direction through
    the fall by almost nothing, so the check sees only the tilt's own change between the
    rests, within its 5° floor: it passes, but beyond what the sensors' errors explain, and
    says what that means, because the final inclination is then confident and wrong (the
    spin between the rests is what tells the tilt from the accelerometer's bias).  Genuine
    launches get no such note."""
    for record in genuine:
        assert findings(record)[cons.GRAVITY].doubt == ""
    record, truth = launch(7, "ramp", 100.0, spin_deg_s=60.0, final_tilt_deg=3.5)
    wrong = replace(record, gyro=np.radians(record.gyro))
    f = findings(wrong)[cons.GRAVITY]
    assert f.passed and "gyro scale error" in f.doubt, f
    recon = reconstruct(wrong)
    assert any("more than the sensors' errors explain" in n for n in recon.notes)
    error = recon.values["final_inclination_deg"] - truth.final_inclination_deg
    assert abs(error) > 3.0 * recon.sigma["final_inclination_deg"]
    assert not any("errors explain" in n for n in reconstruct(record).notes)


def test_no_rests_no_checks(make_record):
    record = make_record(n=400)  # static: no rest before a release, no rest after a stop
    ev = ev_mod.detect_events(record.t, record.gyro, record.accel, long_axis="z", g=G)
    assert cons.check_launch(record, ev, g=G) == ()


def test_reconstruct_refuses_or_marks_untrustworthy(genuine):
    bad = replace(genuine[0], depth=-genuine[0].depth)
    with pytest.raises(cons.InconsistentRecordError, match=r"wrong sign.*--accept-inconsistent"):
        reconstruct(bad)
    recon = reconstruct(bad, ReconstructSettings(accept_inconsistent=True))
    assert recon.verdict == "untrustworthy"
    assert recon.details()["trustworthy"] is False
    assert any(n.startswith("NOT TRUSTWORTHY") and "wrong sign" in n for n in recon.notes)
    ok = reconstruct(genuine[0])
    assert ok.details()["trustworthy"] is True
    assert ok.verdict != "untrustworthy"


def test_a_gyro_clipped_by_a_fast_spin_is_not_taken_for_a_unit_mistake():
    """A spin past the gyro's range leaves the rotation about the long axis unknown; a tilted
    pile's gravity direction then turns with it (6.5° here), which the check allowed for only
    as the sensors' noise and refused as a gyro in °/s.  The allowance grows by twice the
    angle of the gravity direction from the clipped axis."""
    from jaxins import clipping

    rng = np.random.default_rng(2)
    config = sim.sample_launch_config(rng, base=BASE, spin_rate_deg_s=450.0, final_tilt_deg=2.5)
    record, truth = sim.simulate_launch(2, config, sim.sample_sensor_config(rng))
    assert truth.saturated_gyro > 300
    ev = ev_mod.detect_events(record.t, record.gyro, record.accel, long_axis="z", g=G)
    blind = {f.check: f for f in cons.check_launch(record, ev, g=G)}[cons.GRAVITY]
    assert not blind.passed
    clip = clipping.clip_levels(record.gyro)
    seen = {f.check: f for f in cons.check_launch(record, ev, g=G, gyro_clip=clip)}
    assert seen[cons.GRAVITY].passed
    assert seen[cons.GRAVITY].allowed == pytest.approx(blind.allowed + 5.0, abs=0.6)


def test_the_long_axis_must_be_near_vertical_before_release(genuine):
    """A pile hangs near vertical before release: a wrong --long-axis reads 90° there, and a
    reversed accelerometer 180°; the sentence names the axis nearest to up."""
    record = genuine[0]
    for axis in ("x", "y", "z", "-x", "-y", "-z"):
        moved = cons.MOUNTING  # the same record, mounted with `axis` along the pile
        k = "xyz".index(axis[-1])
        sign = -1.0 if axis.startswith("-") else 1.0
        # body axis k reads what z read (times the sign); a right-handed cyclic permutation
        order = [(k + 1) % 3, (k + 2) % 3, k]
        gyro = np.empty_like(record.gyro)
        accel = np.empty_like(record.accel)
        gyro[:, order], accel[:, order] = record.gyro, record.accel
        if sign < 0:  # turned 180° about the pile's x axis
            gyro[:, order[1:]] *= -1
            accel[:, order[1:]] *= -1
        mounted = replace(record, gyro=gyro, accel=accel)
        ev = ev_mod.detect_events(mounted.t, mounted.gyro, mounted.accel, long_axis=axis, g=G)
        right = {f.check: f for f in cons.check_launch(mounted, ev, g=G, long_axis=axis)}
        assert right[moved].passed and right[moved].measured < 5.0, right[moved]
        if axis == "z":
            continue
        ev = ev_mod.detect_events(mounted.t, mounted.gyro, mounted.accel, long_axis="z", g=G)
        (wrong,) = (
            f for f in cons.check_launch(mounted, ev, g=G, long_axis="z") if f.check == moved
        )
        assert not wrong.passed and wrong.measured > 80.0
        assert f"--long-axis={axis}" in wrong.message, wrong.message
    flipped = replace(record, accel=-record.accel)
    ev = ev_mod.detect_events(flipped.t, flipped.gyro, flipped.accel, long_axis="z", g=G)
    (wrong,) = (f for f in cons.check_launch(flipped, ev, g=G, long_axis="z") if f.check == moved)
    assert not wrong.passed and wrong.measured > 170.0
    assert "--long-axis=-z; if z is, the accelerometer's signs are reversed" in wrong.message


def test_a_wrong_long_axis_is_refused_in_one_sentence(genuine):
    record = genuine[1]
    mounted = replace(
        record, gyro=record.gyro[:, [2, 0, 1]], accel=record.accel[:, [2, 0, 1]]
    )  # body x along the pile
    with pytest.raises(cons.InconsistentRecordError, match=r"--long-axis=x.*--accept-inconsistent"):
        reconstruct(mounted)
    assert reconstruct(mounted, ReconstructSettings(long_axis="x")).verdict != "untrustworthy"


def test_a_static_record_is_not_held_to_a_hanging_pile(make_record):
    record = make_record(n=400, tilt_deg=90.0)  # a bench test, lying on its side
    ev = ev_mod.detect_events(record.t, record.gyro, record.accel, long_axis="z", g=G)
    assert ev.static
    assert cons.check_launch(record, ev, g=G, long_axis="z") == ()
