"""``parachute-sim plan SPEC.yaml (--target LAT,LON | --target-east E --target-north N) [--aim
mean|median] [--tolerance M] [--release-heading DEG] [--release-speed M/S] [--out DIR]``: the release
point that puts the mean (or median) landing point of the SPEC's Monte Carlo on the target
(:mod:`parachute_sim.analysis.plan`). DIR receives ``plan.json`` and the planned run's Monte Carlo
outputs (``cases.parquet``, ``summary.json``, ``landing.geojson`` and the figures), placed at the
release point. The scheduler options are ``montecarlo``'s.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from parachute_sim.cli.montecarlo import fly_in, scheduler, whole
from parachute_sim.cli.options import Interrupted, UsageError, positive
from parachute_sim.cli.output import user_path

#: The farthest target from the SPEC's origin (m): the dynamics' ground is flat.
MAX_TARGET_DISTANCE_M = 100_000.0


def lat_lon(text: str) -> tuple[float, float]:
    """--target: LAT,LON in deg."""
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        lat = lon = math.nan
    if len(parts) != 2 or not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}; expected LAT,LON in degrees (latitude -90 to 90, "
                                         "longitude -180 to 180), e.g. 47.37,8.54")
    return lat, lon


def metres(text: str) -> float:
    """A finite distance in m."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number of metres")
    return value


def heading(text: str) -> float:
    """--release-heading: deg toward, clockwise from north, in [0, 360)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value < 360.0:
        raise argparse.ArgumentTypeError(f"{text!r}; expected degrees in [0, 360), clockwise from north")
    return value


def release_aircraft(spec) -> tuple[float, float]:
    """(heading deg, ground speed m/s) of the aircraft of a SPEC that starts at release: its
    nominal release_heading, and the nominal release's ground speed along it (release_speed at
    release_flight_path, and the wind at the release along the heading)."""
    from parachute_sim.analysis.montecarlo import case_inputs, case_parameters
    from parachute_sim.physics.registry import model_of
    params = case_parameters(case_inputs(spec.nominal(), 0))
    heading_deg = params.release_heading % 360.0
    state = model_of(params).initial_state()
    h = math.radians(heading_deg)
    return heading_deg, state[3] * math.sin(h) + state[4] * math.cos(h)


def add_arguments(parser) -> None:
    """Options of ``parachute-sim plan``."""
    parser.add_argument("spec", metavar="SPEC.yaml", help="the drop's Monte Carlo SPEC (YAML)")
    parser.add_argument("--target", type=lat_lon, metavar="LAT,LON",
                        help="the target (deg, WGS-84); needs the SPEC's origin_latitude/longitude")
    parser.add_argument("--target-east", type=metres, metavar="E", help="the target east of the "
                        "SPEC's world origin (m); with --target-north")
    parser.add_argument("--target-north", type=metres, metavar="N", help="the target north of it (m)")
    parser.add_argument("--aim", choices=("mean", "median"), default="mean",
                        help="the landing points' statistic put on the target (default mean)")
    parser.add_argument("--tolerance", type=positive(1e6), default=1.0,
                        help="the largest distance of the aim point from the target, m (default 1)")
    parser.add_argument("--release-heading", type=heading, metavar="DEG",
                        help="the aircraft's heading at the release (deg toward, clockwise from north): "
                             "plan.json gives the target's along- and cross-track distances (a SPEC "
                             "with start 'release' flies its own release_heading)")
    parser.add_argument("--release-speed", type=positive(1e3), metavar="M/S",
                        help="the aircraft's ground speed (m/s, with --release-heading): the time from "
                             "the release to abeam the target")
    parser.add_argument("--cases", type=whole(1), default=None, help="number of cases (wins over SPEC's)")
    parser.add_argument("--seed", type=whole(0), default=None, help="seed (wins over SPEC's)")
    parser.add_argument("--out", default="out/plan", help="output directory (default out/plan)")
    parser.add_argument("--scheduler", type=scheduler, default="none",
                        help="none (default), processes, local or tcp://HOST:PORT, as montecarlo's")
    parser.add_argument("--workers", type=whole(1), default=None,
                        help="worker processes of 'processes' and 'local' (default: one per core)")
    parser.add_argument("--no-figures", action="store_true", help="no figures")


def _target(args, spec):
    """The target (east, north) in m in the SPEC's world frame."""
    from parachute_sim.analysis.montecarlo import origin_of_spec
    from parachute_sim.physics.place import PLACE_PARAMETERS, ground_east_north
    by_metres = (args.target_east is not None, args.target_north is not None)
    if args.target is not None and any(by_metres):
        raise UsageError("--target and --target-east/--target-north: give the target one way")
    if args.target is not None:
        if not all(n in spec.parameters for n in PLACE_PARAMETERS[:2]):
            raise UsageError("--target LAT,LON: the SPEC does not place the drop; give its "
                             "parameters origin_latitude and origin_longitude (or --target-east and "
                             "--target-north in m)")
        target = ground_east_north(origin_of_spec(spec), *args.target)
        if math.hypot(*target) > MAX_TARGET_DISTANCE_M:
            raise UsageError(f"--target: {math.hypot(*target) / 1000:,.0f} km from the SPEC's origin; "
                             f"expected within {MAX_TARGET_DISTANCE_M / 1000:g} km (the drop's ground "
                             "is flat: put the origin near the drop)")
        return target
    if not all(by_metres):
        raise UsageError("the target: --target LAT,LON, or both --target-east E and --target-north N (m)")
    return args.target_east, args.target_north


def run(args) -> int:
    """``parachute-sim plan``: plan the release, write plan.json and the footprint; exit status."""
    from parachute_sim.analysis.montecarlo import (
        DEFAULT_CHUNK_SIZE,
        load_spec,
        regime_warnings_of,
        summary,
        write_outputs,
    )
    from parachute_sim.analysis.plan import plan, plan_json, target_from_release
    from parachute_sim.physics.files import write_text
    if args.release_speed is not None and args.release_heading is None:
        raise UsageError("--release-speed needs --release-heading (the time is along the track)")
    spec = load_spec(args.spec, args.cases, args.seed)
    aircraft = (args.release_heading, args.release_speed)
    if spec.releases:
        if args.release_heading is not None:
            raise UsageError("--release-heading: the SPEC flies start 'release' on its own "
                             "release_heading and release_speed; leave the options out (set them "
                             "in the SPEC)")
        aircraft = release_aircraft(spec)
    target = _target(args, spec)
    for line in regime_warnings_of(spec):
        print(f"parachute-sim: warning: {line}", file=sys.stderr)
    out = Path(args.out)

    def fly(client, progress):
        return plan(spec, target, args.aim, args.tolerance, client=client,
                    chunk_size=DEFAULT_CHUNK_SIZE, progress=progress)
    planned, wall = fly_in(out, spec.cases, args.scheduler, args.workers, fly,
                           lambda: f"nothing written to {out}")
    summary_document = summary(planned.frame)
    document = plan_json(planned, summary_document["landing"], *aircraft)
    try:
        with user_path("--out", out):
            paths = write_outputs(planned.frame, out, with_figures=not args.no_figures,
                                  target=target_from_release(planned), document=summary_document)
            write_text(out / "plan.json", json.dumps(document, indent=2, allow_nan=False) + "\n")
    except KeyboardInterrupt:
        raise Interrupted(f"plan.json not written to {out}") from None
    if planned.miss_m > planned.tolerance_m:
        print(f"parachute-sim: warning: the {planned.aim} landing point is {planned.miss_m:.3f} m from "
              f"the target after {planned.iterations} corrections (tolerance {planned.tolerance_m:g} m)",
              file=sys.stderr)
    lat, lon = planned.release_place
    print(f"plan: release at {lat:.6f}, {lon:.6f} ({planned.release[0]:.1f} m east, "
          f"{planned.release[1]:.1f} m north of the origin); the {planned.aim} landing point "
          f"{planned.miss_m:.3f} m from the target; {spec.cases} cases in "
          f"{wall:.2f} s; wrote {len(paths) + 1} files to {out}")
    return 0
