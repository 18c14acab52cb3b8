"""The speed benchmark's runs (their accuracy, not their timing) and the figures' envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_pin.benchmarks.speed import (
    campaign_throughput,
    simulate_speed,
    speed_targets,
    step_accuracy,
)
from smc_pin.plots import envelope


def test_envelope_keeps_what_a_line_shows():
    rng = np.random.default_rng(0)
    t = np.arange(100_003) * 1e-4
    y = np.sin(t) + rng.choice([-1.0, 1.0], t.size)  # chattering about a slow curve
    te, ye = envelope(t, y, bins=1000)
    assert te.size < 4100 and np.all(np.diff(te) > 0)  # few samples, in time order
    np.testing.assert_array_equal(ye, y[np.searchsorted(t, te)])  # samples of y, not new ones
    width = t.size // 1000
    for b in (0, 417, 999):  # every bin's extremes and ends are kept
        seg = slice(b * width, (b + 1) * width)
        for x in (y[seg].min(), y[seg].max(), y[seg][0], y[seg][-1]):
            assert x in ye[(te >= t[seg][0]) & (te <= t[seg][-1])]
    assert te[-1] == t[-1] and te[0] == t[0]
    short_t, short_y = envelope(t[:3000], y[:3000], bins=1000)
    assert short_t.size == short_y.size == 3000  # under four samples a bin: whole


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_simulate_and_its_bare_loop_track_alike(engine):
    row = simulate_speed("ur5", engine, duration=0.3, rounds=1)
    assert row.plant_dt == pytest.approx(1e-3)  # the chosen step: one a period on ur5
    assert abs(row.rms_rel) < 0.01  # the bare loop at 10 kHz and simulate agree
    assert row.rms_loop_deg > 0 and math.isfinite(row.speedup)


def test_step_accuracy_rows_compare_the_chosen_step_with_10khz():
    rows = step_accuracy(
        arms=("su_leung_2link",), engines=("pinocchio",), sensings=("exact",), duration=1.0,
        paper_duration=1.0,
    )  # fmt: skip
    assert [r.case for r in rows] == [
        "su_leung_2link/pinocchio/exact",
        "paper arm, law (8)-(10) at 1 kHz/nominal",
        "paper arm, law (8)-(10) at 1 kHz/load",
    ]
    for r in rows:
        assert r.rms_chosen_deg == pytest.approx(r.rms_fixed_deg, rel=0.01)
        assert 1e-4 < r.plant_dt <= 1e-3
    targets = speed_targets([], rows, [], None)
    assert targets[0]["met"] and "3" in targets[0]["target"]


def test_campaign_throughput_runs_a_spec_in_a_fresh_process(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        '[campaign]\nname = "tiny"\nepisodes = 2\nduration = 0.1\nrobots = ["su_leung_2link"]\n'
        'controllers = ["smc"]\nplants = ["pinocchio"]\nsensing = ["exact"]\n'
    )
    (row,) = campaign_throughput(spec)
    assert row.source == "this commit" and row.episodes == 2
    assert row.episodes_per_core_s > 0 and math.isfinite(row.mean_rms_deg)
