"""The ``deltahands`` command line."""

from __future__ import annotations

import argparse
import sys

from .errors import DeltaHandsError


def _workspace(args) -> int:
    from .hands import resolve_hand
    from .workspace import hand_extents, plot_hand, plot_sweep, sweep_extents

    if args.sweep:
        print("one finger, D_e = 6 mm, stroke = 20 mm: workspace x, y, z (mm)")
        for db, dl, size in sweep_extents():
            print(f"D_b = {db * 1e3:.0f} mm, D_l = {dl * 1e3:.0f} mm: {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} mm")
        if args.plot:
            plot_sweep(args.plot)
            print(f"plot: {args.plot}")
        return 0
    hand = resolve_hand(args.hand)
    ext = hand_extents(hand, args.resolution)
    print(f"hand {hand.name}: {hand.num_fingers} fingers, {hand.num_actuators} actuators")
    for k, s in enumerate(ext["finger"]):
        print(f"finger {k} workspace: {s[0]:.1f} x {s[1]:.1f} x {s[2]:.1f} mm (x, y, z in the finger frame)")
    h = ext["hand"]
    print(f"hand workspace along x, y, z: {h[0]:.1f} x {h[1]:.1f} x {h[2]:.1f} mm")
    dirs = sorted({round(float(d), 1) for d in ext["directions"]})
    print("hand workspace along the finger directions: " + " x ".join(f"{d:.1f}" for d in dirs) + " mm")
    if args.plot:
        plot_hand(hand, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _characterize(args) -> int:
    from . import characterize
    from .hands import resolve_hand

    hand = resolve_hand(args.hand)
    fn = {"forces": characterize.forces, "kinematics": characterize.kinematics, "workspace": characterize.workspace}[args.experiment]
    kwargs = {"plot_dir": args.plot_dir}
    if args.grid is not None:
        kwargs["grid"] = args.grid
    fn(hand, **kwargs)
    if args.plot_dir:
        print(f"plots: {args.plot_dir}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="deltahands", description="DeltaHands gym tools")
    sub = p.add_subparsers(dest="command", required=True)
    w = sub.add_parser("workspace", help="print and plot a hand's fingertip workspace")
    w.add_argument("--hand", default="paper-9", help="preset name or TOML path (default paper-9)")
    w.add_argument("--plot", help="write a PNG of the top and side views here")
    w.add_argument("--resolution", type=int, default=41, help="samples per actuator (default 41)")
    w.add_argument("--sweep", action="store_true", help="one finger over D_b in {15,20,25} mm and D_l in {35,45,55} mm")
    w.set_defaults(func=_workspace)
    c = sub.add_parser("characterize", help="run the paper's characterisation experiments in simulation")
    c.add_argument("experiment", choices=["forces", "kinematics", "workspace"])
    c.add_argument("--hand", default="paper-9", help="preset name or TOML path; finger 0's geometry is tested")
    c.add_argument("--plot-dir", help="save PNG figures here")
    c.add_argument("--grid", type=int, help="actuation grid points per axis (default 5, the paper's grid)")
    c.set_defaults(func=_characterize)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except DeltaHandsError as exc:
        print(f"deltahands: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
