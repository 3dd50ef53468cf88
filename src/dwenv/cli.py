"""The ``dwenv`` command line.

``dwenv fig4`` reproduces the paper's Fig. 4 downwash scenario and ``dwenv overflight``
flies its crossing at other gaps and offsets; ``dwenv force-curve``
plots every downwash model against the measured data (docs/MODEL.md); ``dwenv record``
and ``dwenv replay`` save an episode and turn it into a video; ``dwenv sweep`` runs a
grid of configs x policies on Ray (docs/SWEEPS.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from dwenv.outputs import prepare_output, remove_created
from dwenv.validation import check_seed


def _seed(text: str) -> int:
    """An argparse type: a seed, as :func:`dwenv.validation.check_seed` takes it."""
    try:
        return check_seed("seed", int(text), optional=False)
    except ValueError:  # not an integer, or a negative one
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 0") from None


def _downwash_fields(args: argparse.Namespace) -> dict:
    """The ``downwash_params`` fields the flags set; ``EnvConfig`` sizes them for the
    vehicle (so ``--set vehicle=...`` works too)."""
    from dwenv.physics.params import PAPER_LITERAL

    out = dict(PAPER_LITERAL) if getattr(args, "profile", "default") == "paper" else {}
    if args.force_model is not None:
        out["force_model"] = args.force_model
    return out


def _fig4_config(args: argparse.Namespace):
    """The Fig. 4 flight the flags and overrides describe (``fig4``, ``overflight``)."""
    from dwenv.experiments import fig4

    # Fig. 4 flies two UAVs of its own scenario: of the EnvConfig fields it takes the
    # physics ones, vehicle, downwash_params.* and quad.* (the same keys as elsewhere).
    over = _overrides(args)
    allowed = {"vehicle", "downwash_params", "quad", "dt", "arrival_tol"}
    bad = sorted(set(over) - allowed)
    if bad:
        raise ValueError(f"{args.command} --set/--config: field(s) {bad} do not apply to "
                         f"Fig. 4; allowed: {sorted(allowed)}")
    from dwenv.overrides import build_config

    env = build_config({"vehicle": args.vehicle, "downwash_params": _downwash_fields(args),
                        "quad": ({} if args.att_omega is None
                                 else {"att_omega": args.att_omega}),
                        "arrival_tol": args.arrival_tol}, over)
    return fig4.Fig4Config(arrival_tol=env.arrival_tol, duration=args.duration, dt=env.dt,
                           downwash=env.downwash_params, quad=env.quad,
                           vehicle=env.vehicle_profile.name)


def cmd_fig4(args: argparse.Namespace) -> int:
    from dwenv.experiments import fig4

    config = _fig4_config(args)
    metrics, trajs = fig4.run(config)
    print(fig4.format_table(metrics, config))
    out = Path(args.out)
    written = fig4.save_outputs(metrics, trajs, config, out, plot=not args.no_plot)
    if args.sensitivity:
        table = fig4.sensitivity_table(config)
        path = out / "fig4_sensitivity.md"
        path.write_text(table + "\n")
        written.append(path)
        print()
        print(table)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_overflight(args: argparse.Namespace) -> int:
    from dwenv.experiments import overflight

    config = overflight.OverflightConfig(gaps=tuple(args.gaps), offsets=tuple(args.offsets),
                                         case=args.case, drop_tol=args.drop_tol,
                                         base=_fig4_config(args))
    rows = overflight.run(config, progress=not args.no_progress)
    print(overflight.format_table(rows, config))
    written = overflight.save(rows, config, args.out, plot=not args.no_plot)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def add_data_args(parser: argparse.ArgumentParser) -> None:
    """The flags that name a measured data set (``calibration.data_from_args`` reads
    them): ``force-curve`` and ``python -m dwenv.experiments.calibration``."""
    parser.add_argument("--data", metavar="BINS.csv", default=None,
                        help="binned pushes of another data set, in the columns of "
                             "dwenv's downwash_bins.csv (default: the Neural-Swarm bins; "
                             "docs/MODEL.md, \"Other data sets\")")
    parser.add_argument("--stacks", metavar="STACKS.csv", default=None,
                        help="its three-vehicle stacks, in the columns of stacks.csv")
    parser.add_argument("--type", action="append", metavar="NAME=PROFILE", default=None,
                        help="the vehicle profile of a vehicle type the data name "
                             "(--type small=crazyflie); repeatable; default: small and "
                             "large as in the Neural-Swarm data")


def cmd_force_curve(args: argparse.Namespace) -> int:
    from dwenv.experiments.calibration import data_from_args
    from dwenv.experiments.force_curve import save_force_curve

    doc = None if args.update_doc is None else Path(args.update_doc)
    data = data_from_args(args)
    for path in save_force_curve(Path(args.out), vehicle=args.vehicle, update_doc=doc,
                                 data=data):
        print(f"wrote {path}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import numpy as np

    import dwenv
    from dwenv.baselines.flocking import NavigationParams, NavigationPolicy
    from dwenv.overrides import build_config
    from dwenv.policy import make_policy, run_parallel
    from dwenv.rendering.recorder import EpisodeRecorder

    base = dict(scenario=args.scenario, shape=args.shape, r_alpha=args.r_alpha,
                h_alpha=args.h_alpha, max_time=args.max_time, downwash=not args.no_downwash,
                vehicle=args.vehicle, downwash_params=_downwash_fields(args))
    env = dwenv.DownwashParallelEnv(build_config(base, _overrides(args)))
    if args.policy == "nav":
        policy = NavigationPolicy(NavigationParams(v_max=env.config.v_max,
                                                   a_max=env.config.a_max))
    elif args.policy == "zero":
        class Zero:
            def reset(self, config, state):
                pass

            def act(self, config, state):
                return np.zeros(state.uav.pos.shape)

        policy = Zero()
    else:
        policy = make_policy(args.policy, rule=args.planner_rule)
    rec = EpisodeRecorder(env.config)
    stats = run_parallel(policy, env, seed=args.seed, recorder=rec)
    path = rec.save(args.out)
    print(f"episode: success {stats['success']}, {stats['time']:.2f} s, "
          f"{stats['collisions']} collision(s), peak downwash {stats['dw_peak']:.1f} m/s^2")
    print(f"wrote {path} ({len(rec)} frames); turn it into a video with: dwenv replay {path}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from dwenv.rendering.recorder import replay

    out = args.out or str(Path(args.file).with_suffix(".gif"))
    path = replay(args.file, out, fps=args.fps, every=args.every)
    print(f"wrote {path}")
    return 0


def _overrides(args: argparse.Namespace) -> dict:
    """``--config FILE`` then ``--set KEY=VALUE`` (later wins), as nested dicts."""
    from dwenv.overrides import load_config_file, merge, parse_sets

    out = load_config_file(args.config) if getattr(args, "config", None) else {}
    return merge(out, parse_sets(getattr(args, "set", None)))


def _eval_config(args: argparse.Namespace):
    from dwenv.overrides import build_config

    base = dict(
        scenario=args.scenario, shape=args.shape, r_alpha=args.r_alpha, h_alpha=args.h_alpha,
        downwash=not args.no_downwash, arrival_tol=args.arrival_tol,
        arrival_rule=args.arrival_rule, max_time=args.max_time, vehicle=args.vehicle,
        downwash_params=_downwash_fields(args))
    return build_config(base, _overrides(args))


def _argv(args: argparse.Namespace) -> dict:
    """The command's arguments, as data (no function objects)."""
    return {k: v for k, v in vars(args).items() if k != "func"}


def _out_dir(args: argparse.Namespace, command: str, label: str, *depends) -> Path:
    """``--out`` if given, else ``results/<command>_<label>_<hash of what the run depends
    on>``, so runs of another config never overwrite each other."""
    if args.out is not None:
        return Path(args.out)
    from dwenv.provenance import config_hash

    return Path("results") / f"{command}_{label}_{config_hash(*depends)}"


def _planner_params(items: list[str] | None, flag: str) -> dict:
    """A scripted planner's parameters by name from ``flag KEY=VALUE`` items (flat: the
    fields of OrcaParams or FlockingParams; :func:`dwenv.policy.make_policy` checks them)."""
    from dwenv.overrides import parse_sets

    params = parse_sets(items, flag, example="arrived_share=1.0")
    nested = sorted(k for k, v in params.items() if isinstance(v, dict))
    if nested:
        raise ValueError(f"{flag}: {nested} are not planner parameters (no dots: the fields "
                         "of OrcaParams or FlockingParams, e.g. tau=0.8)")
    return params


def _policy_name(policy: str) -> str:
    return Path(policy[4:]).stem if policy.startswith("ppo:") else policy


def _print_aggregates(a: dict) -> None:
    lo, hi = a["success_ci95"]
    tt = a["transition_time_mean"]
    tt_text = "-" if tt != tt else f"{tt:.2f} s"  # NaN: no successful episode
    print(f"success {100 * a['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}], "
          f"transition time {tt_text}, collisions "
          f"{100 * a['collision_rate']:.0f}%, stuck {100 * a['stuck_rate']:.0f}%, "
          f"downwash exposure {a['dw_exposure_mean']:.2f} m/s per episode")


def cmd_eval(args: argparse.Namespace) -> int:
    from dwenv.evaluation import evaluate
    from dwenv.policy import make_policy

    config = _eval_config(args)
    params = _planner_params(args.planner_set, "--planner-set")
    res = evaluate(make_policy(args.policy, rule=args.planner_rule, params=params), config,
                   args.episodes, args.seed, progress=not args.no_progress)
    print(f"{args.policy} on {config.scenario} ({config.shape}, r_alpha {config.r_alpha}, "
          f"h_alpha {config.h_alpha}), {args.episodes} episodes, seed {args.seed}; downwash "
          f"{config.downwash_params.force_model if config.downwash else 'off'}, vehicle "
          f"{config.vehicles_label}, planner horizons {args.planner_rule}, arrival "
          f"{config.arrival_rule} within {config.arrival_tol} m")
    _print_aggregates(res.aggregates)
    extra = {"policy": args.policy, "episodes": args.episodes, "seed": args.seed,
             "planner_rule": args.planner_rule, "planner_params": params, "argv": _argv(args)}
    name = _policy_name(args.policy)
    out = _out_dir(args, "eval", name, config, args.episodes, args.seed, args.planner_rule,
                   *([params] if params else []))
    for path in res.save(out, f"eval_{name}_{config.shape}", extra=extra):
        print(f"wrote {path}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from dwenv.evaluation import evaluate, paired_comparison
    from dwenv.overrides import labelled
    from dwenv.policy import make_policy
    from dwenv.provenance import provenance, write_json

    params = [_planner_params(args.planner_set, "--planner-set"),
              _planner_params(args.against_set, "--against-set")]
    if args.policy == args.against and params[0] == params[1]:
        raise ValueError(f"--policy and --against are both {args.policy!r} with the same "
                         "planner parameters: name two policies, or give one of them "
                         "--planner-set / --against-set")
    config = _eval_config(args)
    print(f"on {config.scenario} ({config.shape}, r_alpha {config.r_alpha}, h_alpha "
          f"{config.h_alpha}), the same {args.episodes} episodes from seed {args.seed}; downwash "
          f"{config.downwash_params.force_model if config.downwash else 'off'}, vehicle "
          f"{config.vehicles_label}, planner horizons {args.planner_rule}, arrival "
          f"{config.arrival_rule} within {config.arrival_tol} m")
    policies = (args.policy, args.against)
    labels = [labelled(p, q) for p, q in zip(policies, params, strict=True)]
    names = [_policy_name(p) for p in policies]
    if names[0] == names[1]:
        names[1] += "_against"
    results = []
    for policy, own, label, name in zip(policies, params, labels, names, strict=True):
        results.append(evaluate(make_policy(policy, rule=args.planner_rule, params=own), config,
                                args.episodes, args.seed, progress=not args.no_progress,
                                desc=name))
        print(f"{label}: ", end="")
        _print_aggregates(results[-1].aggregates)
    cmp = paired_comparison(results[0].records, results[1].records)
    lo, hi = cmp["difference_ci95"]
    print(f"paired: {cmp['only_a']} episodes won only by {labels[0]}, {cmp['only_b']} only "
          f"by {labels[1]} ({cmp['both']} by both, {cmp['neither']} by neither); "
          f"difference {100 * cmp['difference']:+.1f} points [{100 * lo:+.1f}, {100 * hi:+.1f}], "
          f"McNemar exact p = {cmp['p_value']:.3g}")
    out = _out_dir(args, "compare", "_vs_".join(names), config, args.episodes, args.seed,
                   args.planner_rule, *([params] if any(params) else []))
    for res, name in zip(results, names, strict=True):
        for path in res.save(out, f"eval_{name}_{config.shape}"):
            print(f"wrote {path}")
    path = write_json(out / f"compare_{names[0]}_vs_{names[1]}_{config.shape}.json", {
        **provenance(config), "policy": args.policy, "against": args.against,
        "planner_params": {"policy": params[0], "against": params[1]},
        "episodes": args.episodes, "seed": args.seed, "argv": _argv(args), "paired": cmp,
        "aggregates": {label: r.aggregates for label, r in zip(labels, results, strict=True)}})
    print(f"wrote {path}")
    return 0


def cmd_table1(args: argparse.Namespace) -> int:
    from dwenv.experiments import table1

    cfg = table1.Table1Config(
        planners=tuple(args.planners), episodes=args.episodes, seed=args.seed,
        arrival_tol=args.arrival_tol, arrival_rule=args.arrival_rule,
        body_height=args.body_height, min_separation=args.min_separation,
        jet_clearance=args.jet_clearance, travel_depth=args.travel_depth,
        downwash=not args.no_downwash, ppo=args.ppo, att_omega=args.att_omega,
        force_model=args.force_model or "jet", vehicle=args.vehicle, dynamics=args.dynamics,
        planner_rule=args.planner_rule, overrides=_overrides(args),
        tuned=tuple(args.tuned or ()))
    out = _out_dir(args, "table1", "paper", cfg)
    workers = _workers(args)
    if args.fresh:
        _drop_journal(out)
    start = time.perf_counter()
    rows = table1.run(cfg, workers=workers, out=out, address=args.address,
                      progress=not args.no_progress)
    wall = time.perf_counter() - start
    print(table1.format_table(rows, cfg))
    where = args.address or f"{workers or os.cpu_count()} worker(s)"
    print(f"wall time {wall:.1f} s on {where} ({sum(r['wall_s'] for r in rows):.1f} s of "
          "episode work; cells finished in an earlier run are reused, --fresh reruns them)")
    for path in table1.save(rows, cfg, out):
        print(f"wrote {path}")
    return 0


def cmd_generalise(args: argparse.Namespace) -> int:
    from dwenv.experiments import generalisation as gen
    from dwenv.overrides import parse_sets

    cfg = gen.GeneralisationConfig(
        policy=args.policy, against=tuple(args.against), sizes=tuple(args.sizes),
        densities=tuple(args.densities), episodes=args.episodes, seed=args.seed,
        planner_rule=args.planner_rule, overrides=_overrides(args),
        policy_overrides=parse_sets(args.policy_set, "--policy-set"))
    key = (cfg.policy, cfg.against, cfg.sizes, cfg.densities, cfg.episodes, cfg.seed,
           cfg.planner_rule, cfg.overrides)
    if cfg.policy_overrides:  # the folders of runs without them keep their names
        key = (*key, cfg.policy_overrides)
    out = _out_dir(args, "generalise", _policy_name(args.policy), *key)
    if args.fresh:
        _drop_journal(out)
    rows = gen.run(cfg, out, workers=_workers(args), address=args.address,
                   progress=not args.no_progress)
    print(gen.format_table(rows))
    for path in gen.save(rows, cfg, out):
        print(f"wrote {path}")
    return 0


def _workers(args: argparse.Namespace) -> int | None:
    """``--workers``, or all cores where Ray is installed and 1 (this process) where not."""
    if args.workers is not None:
        return args.workers
    if args.address:
        return None
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        print("ray is not installed: running in this process (pip install 'dwenv[sweep]' "
              "to use every core)", file=sys.stderr)
        return 1
    return None


def _drop_journal(out: Path) -> None:
    """``--fresh``: forget the cells in ``out`` (not while another run writes there)."""
    from dwenv.sweep.store import SweepStore

    if not out.is_dir():
        return
    with SweepStore(out).writing():
        for name in ("cells.jsonl", "chunks.jsonl"):
            (out / name).unlink(missing_ok=True)


def _drop_study(out: Path) -> None:
    """``tune-shape --fresh``: forget the study and every record it left in ``out`` (its
    trials' and held-out cells too, which a new study asking for the same shapes would
    otherwise read back), and nothing else there."""
    for sub in ("trials", "heldout"):
        _drop_journal(out / sub)
    for name in ("study.db", "tuned.json", "trials.csv", "trials.png", "tune_config.json"):
        (out / name).unlink(missing_ok=True)


def cmd_sweep(args: argparse.Namespace) -> int:
    from dwenv.provenance import config_hash, write_json
    from dwenv.sweep import load_spec, run_sweep
    from dwenv.sweep.plot import plot_sweep, write_summary

    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path("results") / (
        f"sweep_{Path(args.spec).stem}_{config_hash(spec)}")
    if args.fresh:
        _drop_journal(out)
    cells = spec.expand()
    workers = _workers(args)
    print(f"sweep {args.spec}: {len(cells)} cells x {spec.episodes} episodes into {out}")
    start = time.perf_counter()
    records = run_sweep(spec, out, workers=workers, address=args.address,
                        progress=not args.no_progress)
    wall = time.perf_counter() - start
    summary = out / "summary.csv"
    write_summary(records, summary)
    write_json(out / "sweep.json", {**_provenance_only(), "spec": spec, "cells": len(cells),
                                    "wall_s_last_run": wall, "workers": workers,
                                    "address": args.address})
    print(f"{len(records)} cells in {out / 'cells.jsonl'}; wall time {wall:.1f} s")
    print(f"wrote {summary}")
    if args.plot:
        print(f"wrote {plot_sweep(records, out / 'sweep.png')}")
    return 0


def cmd_tune_shape(args: argparse.Namespace) -> int:
    from dwenv.overrides import load_config_file
    from dwenv.provenance import config_hash
    from dwenv.sweep.tune import TuneConfig, run_study

    space = {}
    if args.space:
        space = load_config_file(args.space, "--space")
        space = space.get("space", space)
    cfg = TuneConfig(policy=args.policy, shape=args.shape, space=space, trials=args.trials,
                     episodes=args.episodes, seed=args.seed,
                     heldout_episodes=args.heldout_episodes, heldout_seed=args.heldout_seed,
                     planner_rule=args.planner_rule, base=_overrides(args),
                     sampler_seed=args.sampler_seed)
    cfg.cell({k: lo[0] if isinstance(lo, list) else lo
              for k, lo in cfg.search_space().items()}).config()  # refuse bad keys now
    out = Path(args.out) if args.out else Path("results") / (
        f"tune_{args.policy}_{args.shape}_{config_hash(cfg)}")
    if args.fresh:
        _drop_study(out)
    print(f"tune-shape {args.policy} {args.shape}: {args.trials} trials x {args.episodes} "
          f"paired episodes into {out} (the study resumes from {out / 'study.db'})")
    start = time.perf_counter()
    s = run_study(cfg, out, workers=_workers(args), address=args.address,
                  progress=not args.no_progress)
    wall = time.perf_counter() - start
    b = s["best"]
    lo, hi = b["heldout"]["success_ci95"]
    print(f"best (trial {b['trial']}): {b['params']}; search {100 * b['search_success_rate']:.1f}%"
          f" on {b['search_episodes']} episodes; held-out {100 * b['heldout']['success_rate']:.1f}%"
          f" [{100 * lo:.1f}, {100 * hi:.1f}] on {b['heldout_episodes']} episodes (seed "
          f"{b['heldout_seed']}), transition {_seconds(b['heldout']['transition_time_mean'])}")
    for row in s["paper_shapes"]:
        pc = row["paired"]
        a = row["aggregates"]
        lo, hi = pc["difference_ci95"]
        h = f" h {row['h_alpha']:g}" if row["h_alpha"] is not None else ""
        print(f"  vs paper {row['shape']} {row['r_alpha']:g}{h}: {100 * a['success_rate']:.1f}%,"
              f" paired difference {100 * pc['difference']:+.1f} [{100 * lo:+.1f}, "
              f"{100 * hi:+.1f}] points, McNemar p = {pc['p_value']:.2g}")
    print(f"wall time {wall:.1f} s; wrote {out / 'tuned.json'}, {out / 'trials.csv'}, "
          f"{out / 'trials.png'}")
    return 0


def _seconds(x) -> str:
    return "-" if x is None or x != x else f"{x:.2f} s"


def _provenance_only() -> dict:
    from dwenv.provenance import provenance

    return provenance()


def _needs_train_extra(command: str) -> None:
    """Refuse ``command`` with the install line when torch or SB3 is missing."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ModuleNotFoundError as exc:
        raise ValueError(f"dwenv {command} needs the 'train' extra ({exc.name} is missing): "
                         "pip install torch==2.13.0 && pip install 'dwenv[train]'") from None


def cmd_train(args: argparse.Namespace) -> int:
    _needs_train_extra("train")
    from dwenv.training import main as train_main

    return train_main(args.train_args, prog="dwenv train")


def cmd_distill(args: argparse.Namespace) -> int:
    _needs_train_extra("distill")
    from dwenv.distillation import main as distill_main

    return distill_main(args.distill_args, prog="dwenv distill")


def cmd_models(args: argparse.Namespace) -> int:
    import json

    from dwenv.models import MODELS_DIR, catalogue

    entries = catalogue()
    if args.json:
        print(json.dumps(entries, indent=1))
        return 0
    print("| model (ppo:NAME) | weights | MB | layers over the network | neighbours | acts every |")
    print("| --- | --- | --- | --- | --- | --- |")
    for e in entries:
        weights = "own" if e["weights"] == e["name"] else e["weights"]
        layers = e["layers"] + [f"{what} read up to {e[key]:g} m" for what, key in (
            ("altitude", "altitude_cap"), ("goal distance", "goal_cap"))
            if e[key] is not None]
        print(f"| {e['name']} | {weights} | {e['size_mb']:.2f} | "
              f"{', '.join(layers) or '-'} | {e['n_neighbors'] or '-'} | "
              f"{e['action_repeat']} step(s) |")
    print(f"their figures, commands and learning curves: {MODELS_DIR / 'README.md'}")
    return 0


def cmd_flocking_factors(args: argparse.Namespace) -> int:
    from dwenv.experiments import flocking_factors as ff

    rows = ff.run(args.episodes, args.seed, args.shape, args.r_alpha,
                  downwash=args.downwash)
    table = ff.format_table(rows, args.shape, args.r_alpha, args.downwash)
    print(table)
    for path in ff.save(rows, table, Path(args.out)):
        print(f"wrote {path}")
    return 0


def _add_override_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override any EnvConfig field, nested ones with dots: "
                        "--set scenario_params.n_hover=5 --set downwash_params.force_model=gpd "
                        "(repeatable; applied after --config; both win over the named flags)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="EnvConfig overrides from a TOML or JSON file")


def _add_engine_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="Ray workers on this machine (default: all cores; 1: in this "
                        "process, without Ray)")
    p.add_argument("--address", default=None,
                   help="join this Ray cluster (auto or HOST:PORT) instead of starting one")
    p.add_argument("--fresh", action="store_true",
                   help="forget the cells an earlier run left in the output folder")


def _add_fig4_flight_args(p: argparse.ArgumentParser) -> None:
    """The flags :func:`_fig4_config` reads (``fig4``, ``overflight``)."""
    p.add_argument("--profile", choices=("default", "paper"), default="default",
                   help="default: dwenv's choices (force, overlap, torque); paper: eqs. 6-7, "
                        "17-18 and the paper's sign rule as written (default: %(default)s)")
    _add_physics_args(p)
    p.add_argument("--arrival-tol", type=float, default=0.1,
                   help="a UAV is back at its target once it stays this close, m "
                        "(default: %(default)s)")
    p.add_argument("--duration", type=float, default=8.0,
                   help="simulated time of each flight, s (default: %(default)s)")
    p.add_argument("--att-omega", type=float, default=None,
                   help="attitude natural frequency, rad/s (default: QuadrotorParams)")


def _add_physics_args(p: argparse.ArgumentParser) -> None:
    from dwenv.physics.params import FORCE_MODELS
    from dwenv.physics.vehicles import VEHICLES

    p.add_argument("--force-model", choices=FORCE_MODELS, default=None,
                   help="downwash force model (default: jet, the measured one)")
    p.add_argument("--vehicle", choices=tuple(VEHICLES), default="paper",
                   help="vehicle profile every UAV flies (default: %(default)s)")


def _add_criterion_args(p: argparse.ArgumentParser, rule_default: str) -> None:
    p.add_argument("--arrival-tol", type=float, default=0.1, help="arrival tolerance, m")
    p.add_argument("--arrival-rule", choices=("latched", "simultaneous"), default=rule_default,
                   help="how arrival counts toward success (default: %(default)s)")
    p.add_argument("--no-downwash", action="store_true", help="fly without downwash")
    _add_physics_args(p)


def _add_eval_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default="flocking",
                   help="flocking, orca, orca_jet, nav, choreography or ppo:PATH.zip "
                        "(default: %(default)s)")
    p.add_argument("--scenario", default="paper")
    p.add_argument("--shape", choices=("sphere", "cylinder"), default="sphere")
    p.add_argument("--r-alpha", type=float, default=0.45)
    p.add_argument("--h-alpha", type=float, default=1.2)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--max-time", type=float, default=20.0)
    p.add_argument("--planner-rule", choices=("vehicle", "paper"), default="vehicle",
                   help="scripted planners' horizons: the vehicle's response time, or the "
                        "paper's (ORCA tau = r_alpha / V_max; Table 1) (default: %(default)s)")
    p.add_argument("--planner-set", action="append", metavar="KEY=VALUE",
                   help="a parameter of the scripted planner --policy names, by field name "
                        "(OrcaParams for orca and orca_jet, FlockingParams for flocking; "
                        "docs/BASELINES.md): --planner-set arrived_share=1.0 --planner-set "
                        "tau=0.8; repeatable")
    _add_criterion_args(p, "latched")
    _add_override_args(p)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/<command>_<policy>_<config hash>)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar over the episodes (e.g. when the output is a log)")


def build_parser() -> argparse.ArgumentParser:
    from dwenv import __version__

    parser = argparse.ArgumentParser(prog="dwenv", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dwenv {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("fig4", help="reproduce the paper's Fig. 4 downwash scenario")
    _add_fig4_flight_args(p)
    p.add_argument("--out", default="results/fig4", help="output folder (default: %(default)s)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    p.add_argument("--sensitivity", action="store_true",
                   help="also vary each unstated choice and print the markdown table")
    _add_override_args(p)
    p.set_defaults(func=cmd_fig4)

    from dwenv.experiments.overflight import OverflightConfig

    defaults = OverflightConfig()
    p = sub.add_parser("overflight", help="Fig. 4's crossing at other gaps and offsets: how "
                                          "far above another UAV a UAV may fly")
    _add_fig4_flight_args(p)
    p.add_argument("--gaps", type=float, nargs="+", default=list(defaults.gaps),
                   help="heights of the crossing above the hovering UAV, m "
                        "(default: %(default)s)")
    p.add_argument("--offsets", type=float, nargs="+", default=list(defaults.offsets),
                   help="the hovering UAV's distance from the track, m (default: %(default)s)")
    p.add_argument("--case", choices=("a", "b", "c"), default=defaults.case,
                   help="Fig. 4 case: c = tilted jet and torque (default: %(default)s)")
    p.add_argument("--drop-tol", type=float, default=defaults.drop_tol,
                   help="a gap is safe when the drop stays within this, m "
                        "(default: %(default)s)")
    p.add_argument("--out", default="results/overflight",
                   help="output folder (default: %(default)s)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_override_args(p)
    p.set_defaults(func=cmd_overflight)

    p = sub.add_parser("force-curve", help="plot every downwash model against the measured "
                                           "flight data, and score them")
    p.add_argument("--out", default="results/force_curve",
                   help="output folder (default: %(default)s)")
    p.add_argument("--vehicle", default="paper",
                   help="vehicle profile the curves are drawn for (default: %(default)s)")
    p.add_argument("--update-doc", default=None, metavar="FILE.md",
                   help="rewrite the zoo-table block of this markdown file (docs/MODEL.md)")
    add_data_args(p)
    p.set_defaults(func=cmd_force_curve)

    p = sub.add_parser("record", help="fly one episode and save it for replay")
    p.add_argument("--scenario", default="paper", help="scenario name (default: %(default)s)")
    p.add_argument("--policy", default="nav",
                   help="nav (eq. 23 navigational feedback), zero (no command), flocking, "
                        "orca, orca_jet, choreography or ppo:PATH.zip (default: %(default)s)")
    p.add_argument("--planner-rule", choices=("vehicle", "paper"), default="vehicle",
                   help="scripted planners' horizons (default: %(default)s)")
    p.add_argument("--shape", choices=("sphere", "cylinder"), default="sphere")
    p.add_argument("--r-alpha", type=float, default=0.45)
    p.add_argument("--h-alpha", type=float, default=1.2)
    p.add_argument("--max-time", type=float, default=10.0)
    p.add_argument("--no-downwash", action="store_true")
    _add_physics_args(p)
    p.add_argument("--seed", type=_seed, default=0)
    _add_override_args(p)
    p.add_argument("--out", default="results/episode.npz")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="turn a recorded episode into a GIF or MP4")
    p.add_argument("file", help="a .npz written by dwenv record or EpisodeRecorder")
    p.add_argument("--out", default=None, help="output .gif or .mp4 (default: beside FILE)")
    p.add_argument("--fps", type=int, default=25)
    p.add_argument("--every", type=int, default=4, help="draw every k-th step")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("eval", help="evaluate a planner on many episodes (CSV + JSON)")
    _add_eval_args(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("compare", help="evaluate two planners on the same episodes and test "
                                       "the difference (McNemar)")
    p.add_argument("--against", required=True,
                   help="the policy to compare with (same names as --policy)")
    p.add_argument("--against-set", action="append", metavar="KEY=VALUE",
                   help="a parameter of the --against planner, as --planner-set is for "
                        "--policy; repeatable")
    _add_eval_args(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("train", help="train a PPO policy (train/ppo.py's harness; dwenv "
                                     "train --help lists its arguments)", add_help=False)
    p.add_argument("train_args", nargs=argparse.REMAINDER,
                   help="the training harness's arguments")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("distill", help="teach a plain network to fly as a teacher policy "
                                       "does (DAgger; dwenv distill --help lists its "
                                       "arguments)", add_help=False)
    p.add_argument("distill_args", nargs=argparse.REMAINDER,
                   help="the distillation job's arguments")
    p.set_defaults(func=cmd_distill)

    p = sub.add_parser("models", help="list the committed models (ppo:NAME), their weights "
                                      "and the layers over them")
    p.add_argument("--json", action="store_true", help="as JSON")
    p.set_defaults(func=cmd_models)

    p = sub.add_parser("flocking-factors", help="why flocking fails Table 1: one row per "
                                                "choice that differs from a prototype")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--shape", choices=("sphere", "cylinder"), default="sphere")
    p.add_argument("--r-alpha", type=float, default=0.45)
    p.add_argument("--downwash", action="store_true", help="fly with the measured downwash")
    p.add_argument("--out", default="results/flocking_factors")
    p.set_defaults(func=cmd_flocking_factors)

    p = sub.add_parser("table1", help="reproduce the paper's Table 1")
    p.add_argument("--planners", nargs="+", default=["flocking", "orca"],
                   choices=("flocking", "orca", "orca_jet", "nav"),
                   help="planners to evaluate (default: %(default)s)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--body-height", type=float, default=0.05,
                   help="body disc height for collisions, m (default: %(default)s)")
    p.add_argument("--min-separation", type=float, default=0.3,
                   help="smallest distance between starts, m (default: %(default)s)")
    p.add_argument("--jet-clearance", type=float, default=0.3,
                   help="smallest horizontal distance between starts (and goals), m; 0 "
                        "allows starts in another UAV's jet (default: %(default)s)")
    p.add_argument("--travel-depth", type=float, default=1.0,
                   help="depth of the crossing UAVs' start/goal slabs, m; 0 puts them on "
                        "the box's faces (default: %(default)s)")
    p.add_argument("--ppo", default=None, metavar="PATH.zip",
                   help="also evaluate this learned PPO model as a row")
    p.add_argument("--tuned", nargs="+", default=None, metavar="tuned.json",
                   help="also evaluate the best shape of these dwenv tune-shape studies, "
                        "one row each, on the table's episodes and physics, with the "
                        "planner horizons each study was tuned under")
    p.add_argument("--att-omega", type=float, default=None,
                   help="attitude natural frequency, rad/s (default: the vehicle's)")
    p.add_argument("--dynamics", choices=("quadrotor", "point"), default="quadrotor",
                   help="quadrotor, or the paper's eq. 19 point mass (default: %(default)s)")
    p.add_argument("--planner-rule", choices=("paper", "vehicle"), default="paper",
                   help="planners' horizons: the paper's (ORCA tau = r_alpha / V_max) or "
                        "the vehicle's response time (default: %(default)s)")
    _add_criterion_args(p, "latched")
    _add_override_args(p)
    _add_engine_args(p)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/table1_paper_<config hash>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_table1)

    p = sub.add_parser("generalise", help="a policy against baselines at N = 10, 20, 30 and "
                                          "two densities, paired on held-out episodes")
    p.add_argument("--policy", required=True, help="the policy (ppo:MODEL, or a planner)")
    p.add_argument("--against", nargs="+", default=["orca_jet"],
                   help="baselines, each paired with the policy (default: %(default)s)")
    p.add_argument("--sizes", nargs="+", type=int, default=[10, 20, 30])
    p.add_argument("--densities", nargs="+", type=float, default=[1.0, 0.5],
                   help="relative to the paper's 20 UAVs in 2 x 2 x 1 m (default: %(default)s)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=_seed, default=300_000)
    p.add_argument("--planner-rule", choices=("vehicle", "paper"), default="vehicle")
    _add_override_args(p)
    p.add_argument("--policy-set", action="append", metavar="KEY=VALUE",
                   help="an EnvConfig override for the policy's episodes alone, laid over "
                        "--set (its own shape: --policy-set shape=cylinder --policy-set "
                        "r_alpha=0.4); repeatable; the baselines fly without it")
    _add_engine_args(p)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/generalise_<policy>_<hash>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_generalise)

    p = sub.add_parser("sweep", help="run a sweep spec (TOML) on Ray: configs x policies, "
                                     "written cell by cell, resumable (docs/SWEEPS.md)")
    p.add_argument("spec", help="the sweep spec, .toml or .json")
    _add_engine_args(p)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/sweep_<spec>_<hash>); the same "
                        "folder resumes a killed sweep")
    p.add_argument("--plot", action="store_true",
                   help="draw success over (r_alpha, h_alpha) per planner and model")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("tune-shape", help="search the interaction shape (and planner "
                                          "parameters) with Optuna on Ray (docs/SWEEPS.md)")
    p.add_argument("--policy", default="orca", help="orca, orca_jet or flocking")
    p.add_argument("--shape", choices=("sphere", "cylinder"), default="cylinder")
    p.add_argument("--space", default=None, metavar="FILE",
                   help="TOML/JSON [space] table: parameter = [low, high] or a list of "
                        "choices (r_alpha, h_alpha, planner.<field>, EnvConfig fields); "
                        "default r_alpha [0.3, 0.9], h_alpha [0.3, 3.0]")
    p.add_argument("--trials", type=int, default=40)
    p.add_argument("--episodes", type=int, default=50, help="paired episodes per trial")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--heldout-episodes", type=int, default=200)
    p.add_argument("--heldout-seed", type=_seed, default=300_000)
    p.add_argument("--planner-rule", choices=("paper", "vehicle"), default="paper")
    p.add_argument("--sampler-seed", type=_seed, default=0)
    _add_override_args(p)
    _add_engine_args(p)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/tune_<policy>_<shape>_<hash>); the "
                        "same folder resumes the study")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_tune_shape)
    return parser


_FILE_OUTPUTS = ("record", "replay")  # their --out is a file; every other command's a folder


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    if argv[:1] == ["train"]:  # every further argument, --help too, is the harness's
        args = argparse.Namespace(command="train", func=cmd_train, train_args=argv[1:])
    elif argv[:1] == ["distill"]:
        args = argparse.Namespace(command="distill", func=cmd_distill,
                                  distill_args=argv[1:])
    else:
        args = parser.parse_args(argv)
    created = []
    failed = True
    try:
        out = getattr(args, "out", None)
        if out is not None:  # a bad --out fails here, before any episode is flown
            created = prepare_output(out, file=args.command in _FILE_OUTPUTS)
        rc = args.func(args)
        failed = rc != 0
        return rc
    except (ValueError, ConnectionError) as exc:  # bad configuration or no cluster there:
        print(f"dwenv {args.command}: error: {exc}", file=sys.stderr)  # say what, no traceback
        return 2
    except OSError as exc:  # a file that could not be read or written: name it
        if exc.filename is None:
            raise
        print(f"dwenv {args.command}: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 1
    finally:
        if failed:
            remove_created(created)  # the output folder this run made, if still empty


if __name__ == "__main__":
    sys.exit(main())
