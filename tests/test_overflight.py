"""The overflight envelope: Fig. 4's crossing at other gaps and offsets."""

from __future__ import annotations

import csv
import json
import math

import pytest

from dwenv.cli import main
from dwenv.experiments import fig4, overflight
from dwenv.physics import DownwashParams

SHORT = fig4.Fig4Config(duration=4.0)


def test_the_fig4_geometry_gives_fig4s_numbers():
    """At the paper's gap (0.3 m) on the track, a row is Fig. 4's case, bit for bit."""
    cfg = overflight.OverflightConfig(gaps=(0.3,), offsets=(0.0,), base=SHORT)
    (row,) = overflight.run(cfg)
    flight = overflight.flight_at(SHORT, 0.3, 0.0)
    assert flight.scenario == SHORT.scenario  # the Fig. 4 scenario itself
    ref = fig4.case_metrics(fig4.simulate(SHORT, "c"), SHORT)
    for key in overflight.FIELDS:
        assert row[key] == ref[key], key


def test_drop_shrinks_with_the_gap_and_vanishes_beyond_the_literal_jets_reach():
    cfg = overflight.OverflightConfig(gaps=(0.3, 0.75, 1.5, 3.0), offsets=(0.0, 0.6),
                                      base=SHORT)
    rows = overflight.run(cfg)
    on_track = [r["drop"] for r in rows if r["offset"] == 0.0]
    assert all(a > b for a, b in zip(on_track, on_track[1:], strict=False)), on_track
    assert on_track[0] > 0.1  # the measured jet still drops it 17 cm at 0.3 m
    # the bounded law's jet is a column of radius 2 r_uav: 0.6 m off the track nothing
    # touches the hovering UAV, which stays exactly where it is
    bounded = overflight.OverflightConfig(gaps=(0.3, 1.0), offsets=(0.6,),
                                          base=fig4.Fig4Config(duration=4.0,
                                                               downwash=DownwashParams.bounded()))
    for r in overflight.run(bounded):
        assert r["drop"] == 0.0 and r["horizontal"] == 0.0 and r["max_tilt_bottom"] == 0.0
        assert r["peak_dw"] == 0.0


def test_the_papers_equations_flip_the_hovering_uav_close_under_the_track():
    cfg = overflight.OverflightConfig(gaps=(0.3, 3.0), offsets=(0.0,),
                                      base=fig4.Fig4Config(duration=4.0,
                                                           downwash=DownwashParams.paper()))
    near, far = overflight.run(cfg)
    assert near["flipped"] and near["drop"] > 1.0
    assert not far["flipped"] and far["drop"] < 0.05
    assert overflight.safe_gaps([near, far], 0.05) == {0.0: 3.0}


def test_safe_gap_is_where_every_larger_gap_is_safe():
    def row(gap, drop, flipped=False, offset=0.0):
        return {"gap": gap, "offset": offset, "drop": drop, "flipped": flipped}

    rows = [row(0.3, 0.2), row(0.5, 0.01), row(1.0, 0.06), row(2.0, 0.02), row(3.0, 0.01),
            row(0.3, 0.5, offset=0.2), row(1.0, 0.01, True, offset=0.2),
            row(0.3, 0.0, offset=0.4)]
    # 0.5 m is within the tolerance, but 1.0 m is not: safe from 2.0 m
    assert overflight.safe_gaps(rows, 0.05) == {0.0: 2.0, 0.2: None, 0.4: 0.3}
    assert overflight.safe_gaps(rows, 0.1) == {0.0: 0.5, 0.2: None, 0.4: 0.3}


@pytest.mark.parametrize("kwargs, match", [
    (dict(gaps=(0.3, 0.0)), r"gaps: 0.0 must be a finite number > 0"),
    (dict(gaps=()), "gaps is empty"),
    (dict(offsets=(float("nan"),)), r"offsets: nan must be a finite number >= 0"),
    (dict(offsets=(-0.1,)), r"offsets: -0.1 must be"),
    (dict(case="d"), r"case = 'd': must be one of \('a', 'b', 'c'\)"),
    (dict(drop_tol=-1.0), r"drop_tol = -1.0"),
])
def test_bad_grids_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        overflight.OverflightConfig(**kwargs)


def test_cli_writes_the_table_csv_json_and_figure(tmp_path, capsys):
    out = tmp_path / "ovf"
    assert main(["overflight", "--profile", "paper", "--gaps", "1.0", "0.3", "--offsets", "0",
                 "--duration", "3", "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "force paper" in text and "| 0.3 |" in text and "(flipped)" in text
    data = json.loads((out / "overflight.json").read_text())
    assert [r["gap"] for r in data["rows"]] == [0.3, 1.0]  # sorted
    assert data["config"]["base"]["downwash"]["force_model"] == "paper"
    with (out / "overflight.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["drop"]) for r in rows] == [r["drop"] for r in data["rows"]]
    assert (out / "overflight.png").stat().st_size > 10_000
    cfg = overflight.OverflightConfig(gaps=(0.3, 1.0), offsets=(0.0,),
                                      base=fig4.Fig4Config(duration=3.0,
                                                           downwash=DownwashParams.paper()))
    # the same rows, NaN (never back) written as null in strict JSON
    ref = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
           for r in overflight.run(cfg)]
    assert data["rows"] == ref


def test_cli_refuses_fields_fig4_does_not_fly(capsys):
    assert main(["overflight", "--set", "r_alpha=0.5", "--no-plot", "--no-progress"]) != 0
    assert "overflight --set/--config: field(s) ['r_alpha'] do not apply" in \
        capsys.readouterr().err
