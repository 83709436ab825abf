"""Study: breakaway from a realistic seal friction, before and after friction in the inverse.

The plant (thermal, Karnopp stick-slip, sensor noise, valve lag and delay)
has a seal with 25 N Coulomb and 40 N static friction; the controller is
the improved law, started at rest on the desired state (``start_on_desired``),
on the scenarios of figures 7 and 8. Six controllers:

* ``today`` : the improved law as it is, its Coulomb feedforward at the
  nominal 10 N (the controller's CylinderParameters);
* ``coulomb 25 N`` : the same feedforward told the seal's 25 N Coulomb level;
* ``smooth x0.25`` / ``smooth x1`` : ``friction_compensation="smooth"``, the
  control model's smooth Coulomb/Stribeck friction (25 N / 40 N) along the
  desired motion, smoothing velocity 0.25 or 1 times ``v_stribeck``;
* ``smooth -20 %`` / ``smooth +20 %`` : the smooth feedforward (x1) with both
  friction levels mis-estimated by 20 %.

Printed per run: max position error (mm), max stiffness error (N/m), time
with a valve at +-10 V over the whole run and within the breakaway windows
(the first 0.25 s of each move: 0.5-0.75 s and 2.5-2.75 s), and max |u|
there. Then the sizing with and without the friction margin
(``size_cylinder(..., friction=True)``): fastest move and smallest valve of
the 32 mm cylinder. Run: ``PYTHONPATH=. python benchmarks/friction_breakaway.py``
(about 30 s of CPU; ``--duration`` shortens the runs, ``--offset-start``
starts off the desired state as the main job does).
"""

import argparse

import numpy as np

from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.plant import PlantParameters
from pneumatic_case.bench.scenarios import figure7, figure8
from pneumatic_case.bench.simulation import metrics, simulate

BREAKAWAY_WINDOWS = ((0.5, 0.75), (2.5, 2.75))


def breakaway_figures(run, u_max=10.0):
    """Saturation (s, whole run and breakaway windows) and max |u| (V) in the windows."""
    u = np.maximum(np.abs(run["u_P"]), np.abs(run["u_N"]))
    at_limit = u >= u_max * (1 - 1e-9)
    window = np.zeros_like(at_limit)
    for lo, hi in BREAKAWAY_WINDOWS:
        window |= (run.t >= lo) & (run.t < hi)
    dt = float(run.t[1] - run.t[0])
    return {"saturated_s": float(at_limit.sum() * dt), "breakaway_saturated_s": float((at_limit & window).sum() * dt),
            "breakaway_max_u_V": float(u[window].max()) if window.any() else float("nan")}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="run length (s), default the scenario's")
    parser.add_argument("--coulomb", type=float, default=25.0)
    parser.add_argument("--static", type=float, default=40.0)
    parser.add_argument("--sizing-only", action="store_true", help="skip the closed-loop runs")
    parser.add_argument("--offset-start", action="store_true",
                        help="start 0.5 mm / 10 %% off the desired state, as the main job (max errors from t0 = 0.3 s)")
    args = parser.parse_args(argv)
    seal = CylinderParameters(F_coulomb=args.coulomb, F_static=args.static)
    plant = PlantParameters(cylinder=seal)
    variants = (("today", CylinderParameters(), {}),
                (f"coulomb {args.coulomb:g} N", seal, {}),
                ("smooth x0.25", seal, {"friction_compensation": "smooth", "friction_smoothing": 0.25}),
                ("smooth x1", seal, {"friction_compensation": "smooth", "friction_smoothing": 1.0}),
                ("smooth -20 %", seal.replace(F_coulomb=0.8 * args.coulomb, F_static=0.8 * args.static),
                 {"friction_compensation": "smooth"}),
                ("smooth +20 %", seal.replace(F_coulomb=1.2 * args.coulomb, F_static=1.2 * args.static),
                 {"friction_compensation": "smooth"}))
    start = "offset start" if args.offset_start else "start on desired"
    print(f"plant seal: Coulomb {args.coulomb:g} N, static {args.static:g} N; improved law, {start}")
    print(f"{'scenario':8} {'controller':14} {'max e_y mm':>10} {'max e_K':>8} {'sat s':>6} "
          f"{'break sat s':>11} {'break max|u|':>12}")
    for scenario in (() if args.sizing_only else (figure7(), figure8())):
        for label, params, options in variants:
            controller = FlatnessController(scenario, params, law="improved", **options)
            run = simulate(scenario, params=params, plant_params=plant, controller=controller,
                           duration=args.duration, seed=0, start_on_desired=not args.offset_start)
            m, b = metrics(run), breakaway_figures(run)
            print(f"{scenario.name:8} {label:14} {m['max_position_error_m'] * 1e3:10.2f} "
                  f"{m['max_stiffness_error_N_per_m']:8.1f} {b['saturated_s']:6.3f} "
                  f"{b['breakaway_saturated_s']:11.3f} {b['breakaway_max_u_V']:12.2f}", flush=True)
    print_sizing(seal)


def print_sizing(seal):
    """Fastest move and smallest valve of the 32 mm cylinder, with and without the friction margin."""
    from pneumatic_case.studies.sizing import fastest_move, size_cylinder

    print("sizing, 32 mm bore / 12 mm rod, K_d 2500 N/m:")
    print(f"{'friction levels':16} {'margin':6} {'fastest 12 g/s':>14} {'fastest 5 g/s':>13} {'q_max for 1 s':>13}")
    for label, base in (("nominal", CylinderParameters()), ("seal", seal)):
        levels = f"{label} {base.F_coulomb:g}/{base.F_static:g} N"
        for friction in (False, True):
            fast = [fastest_move(0.032, 0.012, q, base=base, friction=friction) for q in (12e-3, 5e-3)]
            q_min = size_cylinder(0.032, 0.012, (1.0,), (12e-3,), base=base, friction=friction).q_max_min[0]
            print(f"{levels:16} {'yes' if friction else 'no':6} {fast[0]:12.3f} s {fast[1]:11.3f} s "
                  f"{q_min * 1e3:9.2f} g/s")


if __name__ == "__main__":
    main()
