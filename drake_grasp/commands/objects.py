"""`drake-grasp objects ...`: the object catalog, user meshes, contact sheet, rest check, grasps."""

import json
import sys
import time

from drake_grasp.commands import command_parser
from drake_grasp.commands.options import add_option

# What the commands run is imported inside them: the CLI imports every command module to build
# its parser, and `drake-grasp --help` should not wait for pydrake and the object library.

SPLITS = ("train", "heldout", "user")


def register(subparsers) -> None:
    parser = command_parser(
        subparsers, "objects", summary="the object library: list, add, sheet, check, grasps")
    sub = parser.add_subparsers(dest="objects_command", required=True)

    p = command_parser(sub, "list", summary="list catalog (and registered user) objects", run=_list)
    p.add_argument("--split", choices=SPLITS)
    add_option(p, "json", help="one JSON list with every field")
    add_option(p, "seed", default=None, help="catalog seed (default: the fixed one)")
    p.add_argument("--property-coupling", type=float, default=None, metavar="C",
                   help="how far micro-texture and gloss follow friction within a material, 0-1 (default: "
                        "the catalog's PROPERTY_COUPLING, 0 = independent; 1 = one shared finish)")

    p = command_parser(sub, "add", summary="validate and register a mesh file as an object", run=_add)
    p.add_argument("mesh", help="a closed triangle mesh (.obj, .stl, .ply, ...)")
    p.add_argument("--material", required=True, help="one of the material library's names")
    p.add_argument("--mass", type=float, default=None,
                   help="kg (default: density x volume, i.e. solid; give it for hollow objects)")
    p.add_argument("--scale", type=float, default=1.0, help="multiplies the mesh's units to metres")

    p = command_parser(sub, "sheet", summary="render every object with the front camera into one labelled PNG",
                       run=_sheet)
    add_option(p, "out", help="output .png")
    p.add_argument("--split", choices=SPLITS)
    p.add_argument("--columns", type=int, default=10)

    p = command_parser(sub, "check", summary="drop every object in the station; check it rests without penetrating",
                       run=_check)
    p.add_argument("ids", nargs="*", help="object ids (default: all)")
    p.add_argument("--split", choices=SPLITS)
    p.add_argument("--duration", type=float, default=1.0, help="simulated seconds (default 1)")
    add_option(p, "scenario", help="a scenario YAML layered on the defaults "
                                   "(e.g. another table or contact approximation)")
    add_option(p, "json")

    p = command_parser(sub, "grasps", summary="scripted grasps at the paper's random poses and forces; "
                                              "success rate by material and by shape family", run=_grasps)
    p.add_argument("ids", nargs="*", help="object ids (default: the training split)")
    p.add_argument("--trials", type=int, default=2, help="grasps per object")
    add_option(p, "seed")
    p.add_argument("--jobs", type=int, default=1, help="parallel worker processes")
    add_option(p, "out", required=False, default=None, help="also write every trial as JSON lines here")


def _selected(args):
    from drake_grasp.objects import find_object, list_objects

    if getattr(args, "ids", None):
        return [find_object(i) for i in args.ids]
    return list_objects(args.split) if getattr(args, "split", None) else list_objects()


def _list(args) -> int:
    from drake_grasp.objects import DEFAULT_SEED, PROPERTY_COUPLING, list_objects
    from drake_grasp.objects.catalog import property_correlations

    seed = DEFAULT_SEED if args.seed is None else args.seed
    coupling = PROPERTY_COUPLING if args.property_coupling is None else args.property_coupling
    objects = list_objects(args.split, seed=seed, property_coupling=coupling)
    if args.json:
        json.dump([o.to_dict() for o in objects], sys.stdout, indent=1)
        print()
        return 0
    header = f"{'id':34s} {'split':7s} {'family':9s} {'material':12s} {'mass g':>7s} {'size mm (x y z)':>17s} " \
             f"{'mu_s':>5s} {'mu_d':>5s} {'soft':4s} {'fits':4s}"
    print(header)
    for o in objects:
        size = " ".join(f"{1000 * s:.0f}" for s in o.size_m)
        print(f"{o.id:34s} {o.split:7s} {o.family:9s} {o.material:12s} {1000 * o.mass_kg:7.1f} {size:>17s} "
              f"{o.friction_static:5.2f} {o.friction_dynamic:5.2f} {'yes' if o.compliant else 'no':4s} "
              f"{'yes' if o.fits_gripper else 'no':4s}")
    heldout = [o for o in objects if o.split == "heldout"]
    if heldout:
        print("\nheld out (their shape-and-material combinations appear in no training object):")
        for o in heldout:
            print(f"  {o.id}: {o.heldout_reason}")
    counts = {s: sum(o.split == s for o in objects) for s in SPLITS}
    print("\n" + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    r = property_correlations([o for o in objects if o.split != "user"])
    if r["texture_amplitude"] is not None and r["roughness"] is not None:
        print(f"property coupling {coupling:g}: within a material, mu_static's rank correlation with the "
              f"texture amplitude is {r['texture_amplitude']:.2f} and with the roughness {r['roughness']:.2f} "
              f"over {r['objects']} catalog objects (independent draws: +-{r['chance_sd']['texture_amplitude']:.2f})")
    return 0


def _add(args) -> int:
    from drake_grasp.objects import add_user_object

    info, notes = add_user_object(args.mesh, args.material, mass_kg=args.mass, scale=args.scale)
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    size = " x ".join(f"{1000 * s:.0f}" for s in info.size_m)
    print(f"registered {info.id}: {info.material}, {1000 * info.mass_kg:.1f} g, {size} mm, "
          f"narrowest width {1000 * info.min_grasp_width_m:.0f} mm")
    return 0


def _sheet(args) -> int:
    from drake_grasp.object_checks.sheet import contact_sheet, write_png

    objects = _selected(args)
    sheet = contact_sheet(objects, columns=args.columns,
                          progress=lambda o: print(f"rendered {o.id}", file=sys.stderr))
    write_png(args.out, sheet)
    print(f"wrote {args.out}: {len(objects)} objects")
    return 0


def _check(args) -> int:
    from drake_grasp.object_checks.rest import PENETRATION_TOLERANCE_M, check_rest
    from drake_grasp.scenario import load_scenario

    scenario = load_scenario(args.scenario) if args.scenario else None
    objects = _selected(args)
    results = []
    start = time.perf_counter()
    for o in objects:
        r = check_rest(o.id, args.duration, scenario=scenario)
        results.append(r)
        if not args.json:
            flags = "ok  " if r.ok else "FAIL"
            print(f"{flags} {o.id:34s} speed {1000 * r.speed_m_s:7.2f} mm/s  spin {r.angular_speed_rad_s:6.3f} rad/s  "
                  f"depth {1000 * r.penetration_m:6.3f} mm  tilt {r.tilt_rad * 57.2958:5.2f} deg  "
                  f"sim {r.sim_wall_s:5.2f} s", flush=True)
    failed = [r for r in results if not r.ok]
    summary = {"objects": len(results), "passed": len(results) - len(failed),
               "failed": [r.object_id for r in failed], "duration_s": args.duration,
               "penetration_tolerance_mm": 1000 * PENETRATION_TOLERANCE_M,
               "wall_s": round(time.perf_counter() - start, 1)}
    if args.json:
        json.dump({"summary": summary, "results": [r.to_dict() for r in results]}, sys.stdout, indent=1,
                  default=float)
        print()
    else:
        print(f"\n{summary['passed']}/{summary['objects']} objects at rest after {args.duration} s without "
              f"penetrating the table (wall {summary['wall_s']} s)")
    return 0 if not failed else 1


def _grasps(args) -> int:
    from drake_grasp.object_checks.grasps import run_trials, success_table
    from drake_grasp.objects import list_objects

    ids = args.ids or [o.id for o in list_objects("train")]
    out = open(args.out, "w") if args.out else None

    def progress(row):
        status = "error" if row["lifted"] is None else ("lifted" if row["lifted"] else "dropped")
        print(f"{row['object_id']:34s} trial {row['trial']} force {row['force_n']:5.1f} N z {1000 * row['z']:5.1f} mm "
              f"-> {status} {row['error']}", file=sys.stderr, flush=True)
        if out:
            out.write(json.dumps(row) + "\n")
            out.flush()

    rows = run_trials(ids, args.trials, seed=args.seed, jobs=args.jobs, progress=progress)
    if out:
        out.close()
    ran = [r for r in rows if r["lifted"] is not None]
    print(f"{sum(r['lifted'] for r in ran)}/{len(ran)} grasps lifted ({len(rows) - len(ran)} could not run)")
    for key in ("material", "family"):
        print(f"\nby {key}:")
        for group, s, n, rate in success_table(rows, key):
            print(f"  {group:14s} {s:3d}/{n:<3d} {100 * rate:5.1f}%")
    return 0
