"""The downwash model zoo against measured flight data (Neural-Swarm, docs/MODEL.md).

The measured table bins the vertical push ``fc`` (in the lower vehicle's weights,
negative = down) felt by a Crazyflie below another, by vertical gap and horizontal
offset, for the four pairings of the small (32 g) and large (67 g) vehicles. Every
prediction here goes through the same kernel the simulator flies
(:func:`dwenv.physics.downwash_effect`, with one vehicle profile per UAV), with the
upper vehicle hovering level.

Another measured data set in the same columns scores the zoo as well
(:func:`load_flight_data`: its bins, optionally its stacks, and the vehicle profile of
each vehicle type it names; ``dwenv force-curve --data BINS.csv --type NAME=PROFILE``).

``python -m dwenv.experiments.calibration [--fit]`` prints the zoo's scores (and, with
``--fit``, the grid search behind the jet-model constants of the vehicle profiles).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from dwenv.physics import DownwashParams, downwash_effect, rotation_matrix
from dwenv.physics.params import FORCE_MODELS
from dwenv.physics.vehicles import VEHICLES, G, Vehicle, get_vehicle

# The data's two vehicle types and the profiles that describe them.
VEHICLE_OF_TYPE = {"small": "crazyflie", "large": "crazyflie_large"}
PAIRS = (("small", "small"), ("large", "large"), ("small", "large"), ("large", "small"))
PAIR_LABEL = {("small", "small"): "S>S", ("large", "large"): "L>L",
              ("small", "large"): "S>L", ("large", "small"): "L>S"}
MIN_PASSES = 3  # bins resting on fewer passes are shown but not scored in band


# The columns a data set must have: what the predictions and scores read.
BIN_COLUMNS = ("profile", "upper_type", "lower_type", "dz_lo", "dz_hi", "dz_mean",
               "dxy_mean", "n_passes", "fc_mean", "fc_p10", "fc_p90")
STACK_COLUMNS = ("lower_type", "above_types_near_far", "dz_near_mean", "dz_far_mean",
                 "fc_mean")
PROFILES = ("centreline", "lateral")
_TEXT_COLUMNS = ("profile", "upper_type", "lower_type", "above_types_near_far")


def _read_csv(name: str, path: str | Path | None, columns: tuple[str, ...]) -> list[dict]:
    if path is None:
        text = resources.files("dwenv.data").joinpath(name).read_text()
        where = f"dwenv's {name}"
    else:
        path = Path(path)
        if not path.is_file():
            what = "a folder, not a file" if path.is_dir() else "no such file"
            raise ValueError(f"data file {str(path)!r}: {what}")
        text = path.read_text()
        where = repr(str(path))
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    reader = csv.DictReader(lines)
    missing = [c for c in columns if c not in (reader.fieldnames or ())]
    if missing:
        raise ValueError(f"data file {where}: no column(s) {missing}; a data set needs "
                         f"{list(columns)} (docs/MODEL.md, \"Other data sets\")")
    rows = list(reader)
    for line, row in enumerate(rows, start=1):
        for key, value in row.items():
            try:
                row[key] = float(value)
            except (TypeError, ValueError):
                if key in columns and key not in _TEXT_COLUMNS:
                    raise ValueError(f"data file {where}, row {line}: {key} = {value!r}: "
                                     "must be a number") from None
        for key in columns:
            if key in _TEXT_COLUMNS:
                if not (isinstance(row[key], str) and row[key]):
                    raise ValueError(f"data file {where}, row {line}: {key} = {row[key]!r}: "
                                     "must be a name")
            elif not math.isfinite(row[key]):
                raise ValueError(f"data file {where}, row {line}: {key} = {row[key]!r}: "
                                 "must be finite")
        if "profile" in columns and row["profile"] not in PROFILES:
            raise ValueError(f"data file {where}, row {line}: profile = {row['profile']!r}: "
                             f"must be one of {PROFILES}")
    return rows


def load_bins(path: str | Path | None = None) -> list[dict]:
    """The binned table (``downwash_bins.csv``, or a file of the same columns); numbers
    as floats."""
    return _read_csv("downwash_bins.csv", path, BIN_COLUMNS)


def load_stacks(path: str | Path | None = None) -> list[dict]:
    """The three-vehicle stacks (``stacks.csv``, or a file of the same columns); numbers
    as floats."""
    return _read_csv("stacks.csv", path, STACK_COLUMNS)


@dataclass(frozen=True)
class FlightData:
    """One measured data set: binned pushes, optional stacks, and what each of its
    vehicle types is.

    Attributes:
        bins: Rows of the binned table (:func:`load_bins`).
        stacks: Rows of three-vehicle stacks (:func:`load_stacks`); may be empty.
        types: The vehicle profile (name or :class:`Vehicle`) of each type the rows name.
        name: What the data set is called in figures and tables.
    """

    bins: list[dict]
    stacks: list[dict] = field(default_factory=list)
    types: Mapping[str, str | Vehicle] = field(default_factory=lambda: dict(VEHICLE_OF_TYPE))
    name: str = "Neural-Swarm"

    def __post_init__(self):
        named = {r[k] for r in self.bins for k in ("upper_type", "lower_type")}
        for r in self.stacks:
            named.add(r["lower_type"])
            named.update(r["above_types_near_far"].split("+"))
        unknown = sorted(named - set(self.types))
        if unknown:
            raise ValueError(f"FlightData {self.name!r}: vehicle type(s) {unknown} have no "
                             f"profile; give one each (--type NAME=PROFILE, profiles: "
                             f"{tuple(VEHICLES)})")
        for t, v in self.types.items():
            try:
                get_vehicle(v)
            except ValueError as exc:  # an unknown profile name: say for which type
                raise ValueError(f"FlightData {self.name!r}, type {t!r}: {exc}") from None
        for k, r in enumerate(self.stacks, start=1):
            if len(r["above_types_near_far"].split("+")) != 2:
                raise ValueError(f"FlightData {self.name!r}, stack row {k}: "
                                 f"above_types_near_far = {r['above_types_near_far']!r}: "
                                 "must be NEAR+FAR")
        if not self.bins:
            raise ValueError(f"FlightData {self.name!r}: no bins")

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The (upper, lower) type pairs the bins hold: the Neural-Swarm pairs in their
        usual order, then others in the order of their first row."""
        return _pairs(self.bins)


def load_flight_data(bins: str | Path | None = None, stacks: str | Path | None = None,
                     types: Mapping[str, str | Vehicle] | None = None,
                     name: str | None = None) -> FlightData:
    """A measured data set. All ``None``: dwenv's Neural-Swarm bins and stacks, its
    ``small`` and ``large`` types being the ``crazyflie`` and ``crazyflie_large``
    profiles. Otherwise the CSV files given (the columns of :data:`BIN_COLUMNS` and
    :data:`STACK_COLUMNS`; lines starting ``#`` are comments) and the profile of each
    vehicle type they name."""
    if bins is None and stacks is None and types is None:
        return FlightData(load_bins(), load_stacks(), dict(VEHICLE_OF_TYPE),
                          name or "Neural-Swarm")
    if bins is None:
        raise ValueError("load_flight_data: stacks or types given without bins")
    return FlightData(load_bins(bins), load_stacks(stacks) if stacks is not None else [],
                      dict(types or VEHICLE_OF_TYPE), name or Path(bins).stem)


def pair_label(pair: tuple[str, str]) -> str:
    """``S>S``-style labels for the Neural-Swarm pairs, ``UPPER>LOWER`` for others."""
    return PAIR_LABEL.get(pair, f"{pair[0]}>{pair[1]}")


def model_params(force_model: str, **overrides) -> DownwashParams:
    """The zoo member ``force_model`` with its own constants (sizes come per vehicle)."""
    return DownwashParams(force_model=force_model, **overrides)


def _push(params: DownwashParams, vehicles, positions, thrust) -> np.ndarray:
    """Vertical push on every UAV of B level scenes, in its own weights ``(B, N)``."""
    pos = np.asarray(positions, dtype=np.float64)
    rot = rotation_matrix(np.zeros(pos.shape[:-1] + (2,)))
    lin, _ = downwash_effect(pos, rot, thrust, params, vehicles=vehicles)
    return lin[..., 2] / G


def pair_push(params: DownwashParams, upper: str | Vehicle, lower: str | Vehicle, dz, dxy):
    """Push on the lower of two level UAVs, in its weights (negative: down), with the
    upper hovering (``T = m g``) ``dz`` m above and ``dxy`` m beside it (arrays)."""
    dz, dxy = np.broadcast_arrays(np.asarray(dz, float), np.asarray(dxy, float))
    flat_dz, flat_dxy = dz.ravel(), dxy.ravel()
    pos = np.zeros((flat_dz.size, 2, 3))
    pos[:, 0, 2] = 10.0 + flat_dz
    pos[:, 1, 0] = flat_dxy
    pos[:, 1, 2] = 10.0
    thrust = np.full((flat_dz.size, 2), G)
    return _push(params, [upper, lower], pos, thrust)[:, 1].reshape(dz.shape)


def stack_push(params: DownwashParams, top: str | Vehicle, middle: str | Vehicle,
               bottom: str | Vehicle, dz_near, dz_far) -> np.ndarray:
    """Push on the bottom of a centred three-UAV stack, in its weights.

    ``dz_near`` is the gap to the middle UAV, ``dz_far`` to the top one. The top UAV
    hovers; the middle one holds its altitude against the top one's push, so its
    thrust is ``g`` plus that push, as in flight (the data's vehicles hold altitude).
    """
    near, far = np.broadcast_arrays(np.asarray(dz_near, float), np.asarray(dz_far, float))
    n = near.size
    on_middle = pair_push(params, top, middle, far.ravel() - near.ravel(), 0.0)
    pos = np.zeros((n, 3, 3))
    pos[:, 0, 2] = 10.0 + far.ravel()
    pos[:, 1, 2] = 10.0 + near.ravel()
    pos[:, 2, 2] = 10.0
    thrust = np.full((n, 3), G)
    thrust[:, 1] = G * (1.0 - on_middle)
    return _push(params, [top, middle, bottom], pos, thrust)[:, 2].reshape(near.shape)


def _pairs(rows: list[dict]) -> list[tuple[str, str]]:
    """The Neural-Swarm pairs in their usual order, then any other pair of the rows."""
    found = dict.fromkeys((r["upper_type"], r["lower_type"]) for r in rows)
    return [p for p in PAIRS if p in found] + [p for p in found if p not in PAIRS]


def predict_bins(params: DownwashParams, rows: list[dict],
                 types: Mapping[str, str | Vehicle] | None = None) -> np.ndarray:
    """The model's ``fc`` for every bin, at the bin's mean gap and offset; ``types``
    gives each vehicle type's profile (default: the Neural-Swarm ones)."""
    types = VEHICLE_OF_TYPE if types is None else types
    out = np.empty(len(rows))
    for pair in _pairs(rows):
        idx = [k for k, r in enumerate(rows) if (r["upper_type"], r["lower_type"]) == pair]
        upper, lower = (types[t] for t in pair)
        dz = np.array([rows[k]["dz_mean"] for k in idx])
        dxy = np.array([rows[k]["dxy_mean"] for k in idx])
        out[idx] = pair_push(params, upper, lower, dz, dxy)
    return out


def predict_stacks(params: DownwashParams, rows: list[dict],
                   types: Mapping[str, str | Vehicle] | None = None) -> np.ndarray:
    """The model's ``fc`` of the bottom vehicle for every row of ``stacks.csv``."""
    types = VEHICLE_OF_TYPE if types is None else types
    out = np.empty(len(rows))
    for k, r in enumerate(rows):
        near, far = r["above_types_near_far"].split("+")
        out[k] = stack_push(params, types[far], types[near], types[r["lower_type"]],
                            r["dz_near_mean"], r["dz_far_mean"])
    return out


@dataclass(frozen=True)
class Score:
    """How one model does on one (pair, profile) cell of the data."""

    model: str
    pair: str
    profile: str
    n_bins: int
    rmse: float
    bias: float  # mean of model - measured (negative: the model pushes harder)
    mae: float
    in_band: int  # bins with >= MIN_PASSES passes whose prediction is inside [p10, p90]
    scored: int  # bins with >= MIN_PASSES passes


def score_model(params: DownwashParams, rows: list[dict] | None = None,
                label: str | None = None,
                types: Mapping[str, str | Vehicle] | None = None) -> list[Score]:
    """Scores of ``params`` per (pair, profile): RMSE, bias, MAE, bins in band."""
    rows = load_bins() if rows is None else rows
    pred = predict_bins(params, rows, types)
    scores = []
    for pair in _pairs(rows):
        for profile in PROFILES:
            idx = [k for k, r in enumerate(rows)
                   if (r["upper_type"], r["lower_type"]) == pair and r["profile"] == profile]
            if not idx:
                continue
            err = np.array([pred[k] - rows[k]["fc_mean"] for k in idx])
            scored = [k for k in idx if rows[k]["n_passes"] >= MIN_PASSES]
            in_band = sum(rows[k]["fc_p10"] <= pred[k] <= rows[k]["fc_p90"] for k in scored)
            scores.append(Score(label or params.force_model, pair_label(pair), profile,
                                len(idx), float(np.sqrt(np.mean(err**2))), float(err.mean()),
                                float(np.abs(err).mean()), int(in_band), len(scored)))
    return scores


def zoo_scores(rows: list[dict] | None = None,
               types: Mapping[str, str | Vehicle] | None = None) -> list[Score]:
    """Every model of the zoo, with its own constants, against the data."""
    rows = load_bins() if rows is None else rows
    out = []
    for model in FORCE_MODELS:
        out.extend(score_model(model_params(model), rows, types=types))
    return out


def zoo_table(scores: list[Score]) -> str:
    """A markdown table: one row per model and pair, centreline and lateral side by side."""
    lines = ["| model | pair | centreline RMSE | bias | in band | lateral RMSE | bias | in band |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    cells = {(s.model, s.pair, s.profile): s for s in scores}

    def part(score):  # a profile the data set lacks for this pair: dashes
        if score is None:
            return "- | - | -"
        return f"{score.rmse:.3f} | {score.bias:+.3f} | {score.in_band}/{score.scored}"

    for model in dict.fromkeys(s.model for s in scores):
        for pair in dict.fromkeys(s.pair for s in scores):
            c, lat = cells.get((model, pair, "centreline")), cells.get((model, pair, "lateral"))
            if c is None and lat is None:
                continue
            lines.append(f"| {model} | {pair} | {part(c)} | {part(lat)} |")
    return "\n".join(lines)


def fit_jet_constants(rows: list[dict], pairs, etas=None, origins=None,
                      types: Mapping[str, str | Vehicle] | None = None):
    """Grid search of ``(jet_efficiency, jet_origin)`` shared by the vehicles of
    ``pairs`` (equal-size pairs: one vehicle each, or both at once for one scale-free
    set): most bins in band first, then the smallest RMSE.

    Returns ``(eta, origin, bins out of band, scored bins, rmse)``.
    """
    types = VEHICLE_OF_TYPE if types is None else types
    etas = np.round(np.arange(0.25, 0.50, 0.005), 4) if etas is None else etas
    origins = np.round(np.arange(2.0, 9.0, 0.25), 3) if origins is None else origins
    sel = [r for r in rows if (r["upper_type"], r["lower_type"]) in pairs
           and r["n_passes"] >= MIN_PASSES]
    best = None
    for origin in origins:
        for eta in etas:
            vehicles = {t: replace(get_vehicle(types[t]), jet_efficiency=float(eta),
                                   jet_origin=float(origin)) for t in types}
            err, out = [], 0
            for pair in pairs:
                part = [r for r in sel if (r["upper_type"], r["lower_type"]) == pair]
                pred = pair_push(DownwashParams(), vehicles[pair[0]], vehicles[pair[1]],
                                 [r["dz_mean"] for r in part], [r["dxy_mean"] for r in part])
                for r, p in zip(part, pred, strict=True):
                    err.append(p - r["fc_mean"])
                    out += not (r["fc_p10"] <= p <= r["fc_p90"])
            key = (out, float(np.sqrt(np.mean(np.square(err)))))
            if best is None or key < best[0]:
                best = (key, float(eta), float(origin))
    (out, rmse), eta, origin = best
    return eta, origin, out, len(sel), rmse


def data_from_args(args: argparse.Namespace) -> FlightData:
    """The data set the ``--data``, ``--stacks`` and ``--type`` flags name
    (:func:`dwenv.cli.add_data_args`)."""
    types = None
    if args.type:
        types = {}
        for item in args.type:
            name, sep, profile = item.partition("=")
            if not sep or not name or not profile:
                raise ValueError(f"--type {item!r}: must be NAME=PROFILE, e.g. "
                                 "small=crazyflie")
            types[name] = profile
    if args.data is None and (args.stacks is not None or types is not None):
        raise ValueError("--stacks and --type describe a data set: give its bins with "
                         "--data BINS.csv")
    return load_flight_data(args.data, args.stacks, types)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit", action="store_true",
                        help="also rerun the grid search of the jet constants (slow)")
    from dwenv.cli import add_data_args

    add_data_args(parser)
    args = parser.parse_args(argv)
    data = data_from_args(args)
    rows = data.bins
    print(zoo_table(zoo_scores(rows, data.types)))
    stacks = data.stacks
    for rule in ("shadow", "attenuate", "add") if stacks else ():
        err = predict_stacks(DownwashParams(stack_rule=rule), stacks, data.types) - np.array(
            [r["fc_mean"] for r in stacks])
        print(f"stacks, rule {rule}: MAE {np.abs(err).mean():.3f}, bias {err.mean():+.3f}")
    if args.fit and args.data is not None:
        pairs = [p for p in data.pairs if p[0] == p[1]]
        eta, origin, out, n, rmse = fit_jet_constants(rows, pairs, types=data.types)
        print(f"fit of the equal-size pairs {pairs}: jet_efficiency {eta}, jet_origin "
              f"{origin} r_uav: {n - out}/{n} bins in band, RMSE {rmse:.4f}")
    elif args.fit:
        for name, pairs in (("joint (scale-free)", (("small", "small"), ("large", "large"))),
                            ("small", (("small", "small"),)), ("large", (("large", "large"),))):
            eta, origin, out, n, rmse = fit_jet_constants(rows, pairs)
            print(f"fit {name}: jet_efficiency {eta}, jet_origin {origin} r_uav: "
                  f"{n - out}/{n} bins in band, RMSE {rmse:.4f}")


if __name__ == "__main__":
    main()
