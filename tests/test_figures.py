"""Every figure of ``reconstruct``, ``allan`` and ``montecarlo`` is fit to send (those of
``report`` in ``test_report.py``, of ``track`` in ``test_track.py``): a title, labelled axes
(units in the label), and the event lines named in a legend (matplotlib's object model, no
images; the rules in ``_figures.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _figures import problems

from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.reconstruct_plots import FIGURES, figures


@pytest.fixture(scope="module")
def recon():
    rng = np.random.default_rng(4)
    config = sim.sample_launch_config(
        rng, base=sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
    )
    record, _ = sim.simulate_launch(4, config, sim.sample_sensor_config(rng))
    return rc.reconstruct(record)


def test_every_reconstruct_figure_has_a_title_labels_and_named_events(recon):
    made = figures(recon)
    assert set(made) == set(FIGURES)
    for name, fig in made.items():
        assert problems(fig, events=True) == [], name
        assert fig.get_suptitle(), name
        axes = fig.get_axes()
        for ax in axes:
            assert ax.get_ylabel(), (name, ax)
            assert "(" in ax.get_ylabel(), (name, ax.get_ylabel())  # a unit or a qualifier
        assert axes[-1].get_xlabel() == "t (s)", name
        legend = axes[0].get_legend()
        assert legend is not None, name
        names = {text.get_text() for text in legend.get_texts()}
        assert {"release", "impact", "stop"} <= names, (name, names)


def test_angles_are_unwrapped_and_the_tolerance_is_drawn(recon):
    fig = figures(recon)["attitude"]
    phi, psi, theta = fig.get_axes()
    for ax in (phi, psi):
        y = ax.get_lines()[-1].get_ydata()
        # no jump of a whole turn from one sample to the next (a turn through ±180°)
        assert np.nanmax(np.abs(np.diff(y))) < 180.0
    tolerance = recon.prepared.settings.tolerance_deg
    assert any(
        np.allclose(line.get_ydata(), tolerance)
        for line in theta.get_lines()
        if len(line.get_ydata())
    )


def test_long_records_are_drawn_at_every_launch_sample_and_a_subset_elsewhere(monkeypatch):
    """Beyond :data:`PLOT_SAMPLES` samples (lowered here to a quarter of a 100 s record)
    the figures draw every sample from 10 s before the release to 10 s after the stop, one
    in ``stride`` elsewhere and the last, and their titles say so."""
    import jaxins.reconstruct_plots as plots

    config = sim.LaunchConfig(duration_s=100.0, release_time_s=45.0)
    recon = rc.reconstruct(sim.simulate_launch(5, config, sim.SensorConfig())[0])

    n = recon.prepared.inputs.t.shape[0]
    assert plots.plot_rows(recon) == (slice(None), 1)
    monkeypatch.setattr(plots, "PLOT_SAMPLES", n // 4)
    rows, stride = plots.plot_rows(recon)
    rel = np.asarray(recon.prepared.inputs.t) - float(recon.prepared.inputs.t[0])
    launch = (rel >= recon.values["release_time_s"] - 10.0) & (
        rel <= recon.values["stop_time_s"] + 10.0
    )
    assert stride > 1 and set(np.flatnonzero(launch)) <= set(rows)
    assert rows[-1] == n - 1 and np.all(np.diff(rows) > 0)
    outside = rows[~launch[rows]]
    assert np.all(np.diff(outside[:-1]) % stride == 0)
    for name, fig in figures(recon).items():
        assert f"one in {stride} elsewhere" in fig.get_suptitle(), name
        line = fig.get_axes()[-1].get_lines()[-1]
        assert len(line.get_xdata()) in (rows.size, 2), name  # data, or a 2-point marker


@pytest.fixture
def saved(monkeypatch):
    """Every figure a command writes (``Figure.savefig`` recorded, then run)."""
    from matplotlib.figure import Figure

    figs = []
    write = Figure.savefig

    def record(self, *args, **kwargs):
        figs.append(self)
        return write(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    return figs


def test_every_allan_and_montecarlo_figure_is_fit_to_send(saved, tmp_path, capsys):
    from jaxins.cli import main

    bench = Path(__file__).resolve().parents[1] / "data" / "bench.csv"
    assert main(["allan", str(bench), "--channels", "gz", "ax", "--out", str(tmp_path)]) == 0
    assert len(saved) == 2
    argv = ["montecarlo", "2", "--seed", "7", "--batch-size", "2", "--duration", "20"]
    assert main([*argv, "--release", "4", "--out", str(tmp_path / "mc")]) == 0
    assert len(saved) == 3
    capsys.readouterr()
    for fig in saved:
        assert problems(fig) == [], fig.get_suptitle() or fig.get_axes()[0].get_title()


def test_a_record_without_events_is_drawn_without_warnings(make_record):
    """A static record marks no events: no figure asks matplotlib for an empty legend (which
    printed a UserWarning on the command line)."""
    import warnings

    recon = rc.reconstruct(make_record(n=600))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        made = figures(recon)
    assert set(made) == set(FIGURES)
