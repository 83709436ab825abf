"""Run every benchmark and write ``benchmarks/RESULTS.md`` (a ``--quick`` run: ``benchmarks/_work/RESULTS-quick.md``).

One command runs, each in its own process, the benchmark scripts of this
folder and collects the JSON each writes with ``--json FILE``:

=====================  =========================================  ==============================
script                 full run                                   ``--quick``
=====================  =========================================  ==============================
ladder.py              ladders up to N = 1000 cells               up to N = 32
causality_scale.py     1e3 to 1e5 bonds, loops up to 1e4          1e3 bonds
codegen_speed.py       1e6 samples, 5 rounds                      2e4 samples, 2 rounds
closed_loop_speed.py   figures 7 and 8, 3 runs each               1 run each
c_latency.py           2e5 C calls, 5 rounds; ARM cross-compile   2e4 calls, 2 rounds
sizing_speed.py        1000 moves through the generated inverse   50 moves
monte_carlo.py         50 plants x 2 laws, fig8, 2 workers        2 plants
voltage_inverse.py     derivations (3) and 1e5 samples            1 derivation, 5e3 samples
operating_points.py    3 repeats, stable inverses on 2001 points  1 repeat, 201 points
algebraic_loops.py     sizes doubling to 5000, 60 s budget each   up to 25, 10 s budget
nested_deriv..._.py    chains up to 16 links, 60 s budget        up to 2 links
bondgraphtools_...py   N = 4 to 32, then doubling within budget  N = 2, 4
=====================  =========================================  ==============================

It also times, inline, the case study's structural analysis and inversion
from cold (sympy's cache cleared, the ``lru_cache`` of
:func:`pneumatic_case.cylinder.inversion_study.inverse_model` emptied):
``structural_reports()`` (control and thermal models) and
``inverse_model()`` (flow and polynomial servo models), each timed once and
then run again under :mod:`tracemalloc` for its peak memory.

The peak memory of each benchmark process is its maximum resident set size,
from the ``rusage`` of the process (:func:`os.wait4`, the per-child form of
``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``).  Linux counts in it the
parent's resident set at the fork, so the scripts are started first, while
this process is small (its resident set then is reported as a floor), and
the inline part runs last.

The BondGraphTools comparison runs when BondGraphTools can be imported by
this interpreter, or with ``--bgt-python PATH`` naming an interpreter of a
separate virtual environment where ``bondgraphtools==0.4.6`` is installed.

Usage::

    PYTHONPATH=. python benchmarks/run_all.py [--quick] [--out FILE]
                                              [--bgt-python /tmp/bgt-venv/bin/python]
                                              [--only ladder,case_study] [--json FILE]

``--out`` defaults to the tracked ``benchmarks/RESULTS.md`` for a full run
and to the untracked ``benchmarks/_work/RESULTS-quick.md`` (folder created)
for ``--quick``, so that a smoke run never replaces the published figures.

Exit status 0 when every benchmark ran (a benchmark that missed a speed
target still counts as run), 1 otherwise.
"""

import argparse
import datetime
import gc
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

__all__ = ["BENCHMARKS", "case_study_timings", "machine_info", "main", "render", "results_path", "run_script"]

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)

#: name -> (script, arguments of a full run, arguments of a quick run)
BENCHMARKS = {
    "ladder": ("ladder.py", ["--max-n", "1000"], ["--max-n", "32"]),
    "causality_scale": ("causality_scale.py", ["--max-n", "100000", "--loops-max", "10000"],
                        ["--max-n", "1000", "--loops-max", "1000"]),
    "codegen_speed": ("codegen_speed.py", ["--samples", "1000000", "--runs", "5"],
                      ["--samples", "20000", "--runs", "2"]),
    "closed_loop_speed": ("closed_loop_speed.py", ["--repeat", "3"], ["--repeat", "1"]),
    "c_latency": ("c_latency.py", ["--calls", "200000", "--rounds", "5"],
                  ["--calls", "20000", "--rounds", "2", "--python-calls", "300", "--batch", "20000"]),
    "sizing_speed": ("sizing_speed.py", ["--durations", "1000", "--repeat", "5"],
                     ["--durations", "50", "--repeat", "1"]),
    "monte_carlo": ("monte_carlo.py", ["--runs", "50", "--workers", "2"], ["--runs", "2", "--workers", "2"]),
    "voltage_inverse": ("voltage_inverse.py", ["--repeat", "3", "--samples", "100000"],
                        ["--repeat", "1", "--samples", "5000"]),
    "operating_points": ("operating_points.py", ["--repeat", "3", "--samples", "2001"],
                         ["--repeat", "1", "--samples", "201"]),
    "algebraic_loops": ("algebraic_loops.py", ["--max-n", "5000", "--budget", "60"],
                        ["--max-n", "25", "--budget", "10"]),
    "nested_derivative_causality": ("nested_derivative_causality.py", ["--max-n", "16", "--budget", "60"],
                                    ["--max-n", "2", "--budget", "10"]),
    "bondgraphtools_ladder": ("bondgraphtools_ladder.py", ["--sizes", "4,8,16,32"],
                              ["--sizes", "2,4", "--budget", "1"]),
}
ORDER = ("case_study", "ladder", "causality_scale", "codegen_speed", "closed_loop_speed", "c_latency",
         "sizing_speed", "monte_carlo", "voltage_inverse", "operating_points", "algebraic_loops",
         "nested_derivative_causality", "bondgraphtools_ladder")
#: The scripts run first, the inline part last: Linux counts the parent's resident set at the
#: time of the fork in a child's ``ru_maxrss``, so the parent stays small while it starts them.
RUN_ORDER = ORDER[1:] + ORDER[:1]


# ------------------------------------------------------------------ facts


def _version(distribution):
    """Installed version of a distribution, read from its metadata (nothing is imported)."""
    from importlib import metadata

    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "not installed"


def _rss_now():
    """Resident set of this process now (bytes), from /proc; None elsewhere."""
    try:
        with open("/proc/self/status", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return None


def _cpu_model():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_total():
    try:
        with open("/proc/meminfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return None


def machine_info():
    """CPU, memory, interpreter and library versions, date (UTC)."""
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu_count": os.cpu_count(),
        "cpu": _cpu_model(),
        "machine": platform.machine(),
        "system": f"{platform.system()} {platform.release()}",
        "memory_bytes": _memory_total(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "sympy": _version("sympy"),
        "scipy": _version("scipy"),
        "networkx": _version("networkx"),
        "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
    }


# ------------------------------------------------------------------ the inline part


def _cold():
    from sympy.core.cache import clear_cache

    from pneumatic_case.cylinder import inversion_study

    inversion_study.inverse_model.cache_clear()
    clear_cache()
    gc.collect()


def _timed(func):
    _cold()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    func()
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    _cold()
    tracemalloc.start()
    try:
        func()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return {"wall_s": wall, "cpu_s": cpu, "peak_traced_bytes": peak}


def case_study_timings(out=sys.stdout):
    """Cold timings and peak traced memory of the case study's analysis and inversion."""
    t0 = time.perf_counter()
    from pneumatic_case.cylinder import inversion_study

    import_s = time.perf_counter() - t0
    steps = {
        "structural_reports()": inversion_study.structural_reports,
        "inverse_model()": inversion_study.inverse_model,
        "inverse_model('polynomial')": lambda: inversion_study.inverse_model("polynomial"),
    }
    rows = []
    for label, func in steps.items():
        row = {"step": label, **_timed(func)}
        rows.append(row)
        print(f"  {label}: {row['wall_s']:.2f} s cold (CPU {row['cpu_s']:.2f} s), peak traced "
              f"memory {row['peak_traced_bytes'] / 2**20:.1f} MiB", file=out, flush=True)
    inverse = inversion_study.inverse_model()
    return {"benchmark": "case_study", "import_s": import_s, "rows": rows,
            "orders": inverse.orders, "inputs": list(inverse.inputs),
            "max_rss_self_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


# ------------------------------------------------------------------ the scripts


def run_script(script, arguments, *, json_path, python=sys.executable, out=sys.stdout):
    """Run one benchmark script; echo its output; return status, times, peak RSS, log."""
    env = dict(os.environ)
    env["PYTHONPATH"] = REPO + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    command = [python, os.path.join(HERE, script), *arguments, "--json", json_path]
    started = time.perf_counter()
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, bufsize=1)
    log = []
    for line in process.stdout:
        log.append(line)
        out.write("    " + line)
        out.flush()
    process.stdout.close()
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - started
    return {
        "command": " ".join(os.path.relpath(c, REPO) if os.path.isabs(c) and c.startswith(REPO) else c
                            for c in command[1:-2]),
        "status": process.returncode,
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "max_rss_bytes": usage.ru_maxrss * 1024,  # Linux reports KiB
        "log": "".join(log),
    }


# ------------------------------------------------------------------ markdown


def _f(value, digits=3):
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def _mib(value):
    return "–" if value is None else f"{value / 2**20:.1f}"


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _section_case_study(data):
    lines = ["Cold: sympy's cache cleared and `inverse_model`'s `lru_cache` emptied before each step; "
             "the peak memory is from a second, traced run (`tracemalloc`).", ""]
    lines += _table(["step", "wall (s)", "CPU (s)", "peak traced memory (MiB)"],
                    [[f"`{r['step']}`", _f(r["wall_s"], 2), _f(r["cpu_s"], 2), _mib(r["peak_traced_bytes"])]
                     for r in data["rows"]])
    lines += ["", f"Import of `pneumatic_case.cylinder.inversion_study`: {data['import_s']:.2f} s. Inverse model: "
              f"inputs {', '.join(data['inputs'])}, output orders "
              + ", ".join(f"{k} {v}" for k, v in data["orders"].items()) + "."]
    return lines


def _section_ladder(data):
    lines = [f"Pipeline: `{data['pipeline']}` (median of the repeats; order = d log t / d log N "
             "against the previous size).", ""]
    lines += _table(["N", "bonds", "states", "repeats", "read (s)", "equations (s)", "total (s)",
                     "ms/cell", "order"],
                    [[r["n"], r["bonds"], r["states"], r["repeats"], _f(r["read_s"]), _f(r["equations_s"]),
                      _f(r["total_s"]), _f(r["ms_per_cell"], 2), _f(r["order"], 2)] for r in data["rows"]])
    if data.get("peak_memory_bytes") is not None:
        lines += ["", f"Peak traced memory (tracemalloc) at N = {data['peak_memory_n']}: "
                      f"{_mib(data['peak_memory_bytes'])} MiB."]
    return lines


def _section_causality(data):
    lines = ["`assign_causality` alone (no validation, and validated); loops = first read of "
             "`algebraic_loops`.", ""]
    lines += _table(["model", "bonds", "elements", "states", "derivative", "free choices",
                     "no validation (s)", "bonds/s", "validated (s)", "bonds/s", "loops (s)", "loops"],
                    [[r["model"], r["bonds"], r["elements"], r["states"], r["derivative"], r["free_choices"],
                      _f(r["no_validation_s"]), f"{r['no_validation_bonds_per_s']:,.0f}",
                      _f(r["validated_s"]), f"{r['validated_bonds_per_s']:,.0f}", _f(r["loops_s"]),
                      _f(r["algebraic_loops"])] for r in data["rows"]])
    return lines


def _section_codegen(data):
    timings = data["timings"]
    lamb = timings["sympy.lambdify (unsimplified)"]["median_s"]
    hand = timings["hand numpy"]["median_s"]
    lines = [f"Inverse model of the cylinder on {data['samples']:,} samples, median CPU time of "
             f"{data['runs']} rounds (build {data['build_s']:.2f} s).", ""]
    rows = []
    for label, t in timings.items():
        agreement = data["agreement"].get(label, {"max_error": 0.0, "ok": True})
        rows.append([label, _f(t["median_s"] * 1e3, 1), _f(t["min_s"] * 1e3, 1), _f(t["wall_median_s"] * 1e3, 1),
                     f"{lamb / t['median_s']:.2f}x", f"{t['median_s'] / hand:.2f}x",
                     f"{agreement['max_error']:.1e}"])
    lines += _table(["implementation", "median (ms)", "min (ms)", "wall (ms)", "vs lambdify", "vs hand",
                     "max rel. error"], rows)
    lines += ["", "Targets (>= 3x faster than lambdify, <= 1.5x the hand numpy):", ""]
    for label, tg in data["targets"].items():
        lines.append(f"- {label}: {tg['speedup_vs_lambdify']:.2f}x faster than lambdify "
                     f"({'met' if tg['faster_3x_than_lambdify'] else 'missed'}), "
                     f"{tg['ratio_to_hand']:.2f}x the hand code "
                     f"({'met' if tg['within_1.5x_of_hand'] else 'missed'})")
    return lines


def _section_closed_loop(data):
    lines = [f"Plant built once in {data['plant_build_s']:.2f} s; median of {data['repeat']} run(s).", ""]
    lines += _table(["scenario", "simulated (s)", "loop (s)", "setup (s)", "real-time factor", "runs"],
                    [[name, _f(r["simulated_s"], 1), _f(r["loop_s"], 2), _f(r["setup_s"], 2),
                      _f(r["real_time_factor"], 2), ", ".join(f"{x:.2f}" for x in r["real_time_factors"])]
                     for name, r in data["scenarios"].items()])
    return lines


def _section_flat(data, prefix=""):
    """A two-column table of a result's figures (nested keys joined by dots)."""
    rows = []

    def walk(value, key):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{key}.{k}" if key else str(k))
        elif isinstance(value, float):
            rows.append([key, f"{value:.4g}"])
        elif isinstance(value, (int, str, bool)) or value is None:
            rows.append([key, str(value)])
        else:
            rows.append([key, f"({len(value)} values)" if hasattr(value, "__len__") else str(value)])

    walk(data, prefix)
    return _table(["figure", "value"], rows)


def _section_runs(data):
    """One table per list of runs in *data* (a family name to its runs, or ``{"runs": [...]}``)."""
    families = data if all(isinstance(v, dict) for v in data.values()) else {"": data}
    lines = []
    for family, result in families.items():
        runs = result.get("runs") or []
        if family:
            lines += [f"`{family}`" + (f" ({result['unit']})" if result.get("unit") else "") + ":", ""]
        if runs:
            keys = list(runs[0])
            lines += _table(keys, [[r[k] if isinstance(r[k], str) else _f(r[k]) for k in keys] for r in runs])
        if result.get("not_run"):
            lines += ["", f"not run (after a run past the budget): {', '.join(str(n) for n in result['not_run'])}"]
        lines.append("")
    return lines[:-1]


def _section_c_latency(data):
    lines = [f"Per call, median of {data['rounds']} rounds; `C, loop in C`: a generated C driver times "
             f"{data['calls']:,} calls with `clock_gettime` (no ctypes overhead); the vectorised numpy figure "
             f"is a batch of {data['batch']:,} samples divided by its size. Built with "
             f"`{' '.join(data['flags'])}` ({data['compiler']}).", ""]
    lines += _table(["what", "median (us)", "min (us)"],
                    [[r["what"], _f(r["median_us"], 3), _f(r["min_us"], 3)] for r in data["rows"]])
    lines += ["", "Goal: a controller step under 1 us: "
              + ", ".join(f"{law} law {us:.3f} us" for law, us in data["step_us"].items())
              + (" (met)." if data["goal_met"] else " (missed).")]
    if data.get("library_calls"):
        lines += ["", "What a target needs: a C99 compiler, double-precision floating point, and from the C "
                  f"library only {', '.join(f'`{n}`' for n in data['library_calls'])} (math.h); no allocation, "
                  "no global state, no I/O."]
    cross = data.get("cross")
    if cross:
        if not cross.get("available"):
            lines += ["", f"Cross compiler `{cross['compiler']}`: not installed."]
        else:
            lines += ["", f"Cross-compiled with `{cross['version']}` and the same flags: "
                      + "; ".join(f"`{r['source']}` " + (f"ok ({r['bytes']} bytes of object code)" if r["status"] == 0
                                                         else "failed") for r in cross["rows"]) + "."]
    return lines


def _section_bgt(data):
    if not data.get("available"):
        return [f"Not run: {data.get('reason', 'BondGraphTools is not available')}. Install "
                "`bondgraphtools==0.4.6` in a separate virtual environment and pass "
                "`--bgt-python PATH`."]
    lines = [f"BondGraphTools {data['bgt_version']} (sympy {data['bgt_sympy']}, Python {data['bgt_python']}): "
             "`model.constitutive_relations` on the ladder built in Python; this toolkit: "
             "`state_equations(bondgraph.load(path))` from a model file (and the equations alone). "
             "Ratio = BondGraphTools time / ours; order = d log t / d log N.", ""]
    lines += _table(["N", "bonds", "states", "BondGraphTools (s)", "ours, from file (s)", "ours, equations (s)",
                     "ratio", "ratio (equations)", "order BGT", "order ours"],
                    [[r["n"], r["bonds"], r["states"], _f(r["bgt_s"], 2), _f(r["ours_s"], 4),
                      _f(r["ours_equations_only_s"], 4), f"{r['ratio']:.0f}x", f"{r['ratio_equations_only']:.0f}x",
                      _f(r["growth_bgt"], 2), _f(r["growth_ours"], 2)] for r in data["rows"]])
    lines += ["", f"Equations agree at the smallest N (max relative difference "
                  f"{data['max_relative_difference']:.1e})."]
    return lines


_SECTIONS = {
    "case_study": ("Case study: structural analysis and inversion (inline)", _section_case_study),
    "ladder": ("Ladder: model file to state equations (`ladder.py`)", _section_ladder),
    "causality_scale": ("Causality assignment at scale (`causality_scale.py`)", _section_causality),
    "codegen_speed": ("Generated inverse code (`codegen_speed.py`)", _section_codegen),
    "closed_loop_speed": ("Closed-loop simulation (`closed_loop_speed.py`)", _section_closed_loop),
    "c_latency": ("Generated C: inverse and controller step latency (`c_latency.py`)", _section_c_latency),
    "sizing_speed": ("Sizing by inversion: samples per second (`sizing_speed.py`)", lambda d: _section_flat(d)),
    "monte_carlo": ("Closed-loop Monte Carlo (`monte_carlo.py`)", lambda d: _section_flat(d)),
    "voltage_inverse": ("Case study inverted to the valve voltages (`voltage_inverse.py`)",
                        lambda d: _section_flat(d)),
    "operating_points": ("Operating points and stable inverses (`operating_points.py`)",
                         lambda d: _section_flat(d)),
    "algebraic_loops": ("Algebraic loops and coupled derivatives as sparse linear systems (`algebraic_loops.py`)",
                        _section_runs),
    "nested_derivative_causality": ("Nested derivative causality in a loop (`nested_derivative_causality.py`)",
                                    _section_runs),
    "bondgraphtools_ladder": ("BondGraphTools 0.4.6 comparison (`bondgraphtools_ladder.py`)", _section_bgt),
}


def render(results, machine, *, quick):
    """The markdown text of RESULTS.md."""
    mem = machine["memory_bytes"]
    lines = ["# Benchmark results", "",
             f"Written by `benchmarks/run_all.py{' --quick' if quick else ''}` on {machine['date']}.", "",
             "## Machine", ""]
    lines += _table(["", ""], [
        ["CPU", f"{machine['cpu']} ({machine['cpu_count']} CPUs, {machine['machine']})"],
        ["memory", f"{mem / 2**30:.1f} GiB" if mem else "–"],
        ["system", machine["system"]],
        ["Python", machine["python"]],
        ["numpy / sympy / scipy / networkx",
         f"{machine['numpy']} / {machine['sympy']} / {machine['scipy']} / {machine['networkx']}"],
        ["load average at start", _f(machine["load_average"], 2)],
        ["OPENBLAS_CORETYPE", machine["openblas_coretype"] or "unset"],
    ])
    lines += ["", "## Summary", ""]
    rows = []
    for name in ORDER:
        if name not in results:
            continue
        r = results[name]
        run = r.get("run", {})
        rows.append([name, f"`{run.get('command', 'inline in run_all.py')}`",
                     _f(run.get("wall_s", r.get("wall_s")), 1),
                     "ok" if r.get("ok") else f"FAILED ({run.get('status')})",
                     _mib(run.get("max_rss_bytes", (r.get("data") or {}).get("max_rss_self_bytes")))])
    lines += _table(["benchmark", "command", "wall (s)", "status", "peak RSS (MiB)"], rows)
    floor = machine.get("run_all_rss_at_start_bytes")
    lines += ["", "Peak RSS: maximum resident set size of the benchmark's process (`rusage`, which on "
                  "Linux includes the parent's resident set at the fork: "
                  f"{_mib(floor)} MiB for `run_all.py` when it started the scripts); the inline "
                  "case-study part runs last in `run_all.py`'s own process."]
    for name in ORDER:
        if name not in results:
            continue
        title, section = _SECTIONS[name]
        lines += ["", f"## {title}", ""]
        r = results[name]
        if r.get("data") is None:
            tail = (r.get("run", {}).get("log") or r.get("error") or "").strip().splitlines()[-5:]
            lines += ["No results (the benchmark failed):", "", "```", *tail, "```"]
        else:
            lines += section(r["data"])
    return "\n".join(lines) + "\n"


def _check_outputs(args):
    """``--out`` and ``--json`` checked before any benchmark runs (the project's output policy)."""
    from bondgraph.files import check_distinct_outputs, check_output_path

    outputs = [("--out", args.out)] + ([("--json", args.json)] if args.json else [])
    for what, path in outputs:
        check_output_path(path, what=what)
    check_distinct_outputs(outputs)


def _write_atomic(path, text):
    from bondgraph.files import write_atomic

    write_atomic(path, text)


# ------------------------------------------------------------------ main


def build_parser():
    parser = argparse.ArgumentParser(prog="run_all", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes only (a smoke test of a few minutes)")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help="markdown file to write (default: benchmarks/RESULTS.md; with --quick "
                             "benchmarks/_work/RESULTS-quick.md, so a quick run never replaces the "
                             "tracked results)")
    parser.add_argument("--json", metavar="FILE", help="also write every collected result as one JSON file")
    parser.add_argument("--bgt-python", metavar="PATH",
                        help="interpreter of a virtual environment with bondgraphtools==0.4.6")
    parser.add_argument("--only", metavar="NAMES",
                        help=f"comma-separated subset of: {', '.join(ORDER)}")
    return parser


def results_path(quick):
    """Where the markdown goes without ``--out``: the tracked RESULTS.md for a full run only."""
    return os.path.join(HERE, "_work", "RESULTS-quick.md") if quick else os.path.join(HERE, "RESULTS.md")


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = results_path(args.quick)
        if args.quick:
            os.makedirs(os.path.dirname(args.out), exist_ok=True)
    selected = list(ORDER)
    if args.only:
        selected = [name.strip() for name in args.only.split(",") if name.strip()]
        unknown = [name for name in selected if name not in ORDER]
        if unknown:
            parser.error(f"--only: unknown benchmark(s) {', '.join(unknown)} (known: {', '.join(ORDER)})")
    from bondgraph.exceptions import BondGraphError

    try:
        _check_outputs(args)
    except BondGraphError as exc:  # one line, status 2, as every command of the project
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = sys.stdout
    machine = machine_info()
    machine["run_all_rss_at_start_bytes"] = _rss_now()
    print(f"run_all: {machine['cpu_count']} CPUs, Python {machine['python']}, numpy {machine['numpy']}, "
          f"sympy {machine['sympy']}{' (quick)' if args.quick else ''}", file=out, flush=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench-") as folder:
        for name in RUN_ORDER:
            if name not in selected:
                continue
            print(f"\n== {name}", file=out, flush=True)
            if name == "case_study":
                started = time.perf_counter()
                try:
                    data = case_study_timings(out)
                    results[name] = {"ok": True, "data": data, "wall_s": time.perf_counter() - started}
                except Exception as exc:  # noqa: BLE001 - recorded in the report
                    results[name] = {"ok": False, "data": None, "error": f"{type(exc).__name__}: {exc}",
                                     "wall_s": time.perf_counter() - started}
                continue
            script, full, quick = BENCHMARKS[name]
            arguments = list(quick if args.quick else full)
            if name == "bondgraphtools_ladder" and args.bgt_python:
                arguments += ["--bgt-python", args.bgt_python]
            json_path = os.path.join(folder, f"{name}.json")
            run = run_script(script, arguments, json_path=json_path, out=out)
            data = None
            if os.path.exists(json_path):
                with open(json_path, encoding="utf-8") as handle:
                    data = json.load(handle)
            # codegen_speed exits 1 when implementations disagree: the figures are still kept
            results[name] = {"ok": run["status"] == 0 and data is not None, "data": data, "run": run}
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    text = render(results, machine, quick=args.quick)
    text += (f"\nLargest resident set of any benchmark process "
             f"(`resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`): {children / 2**20:.1f} MiB.\n")
    _write_atomic(args.out, text)
    print(f"\nwrote {args.out}", file=out)
    if args.json:
        payload = {"machine": machine, "quick": args.quick,
                   "results": {k: {kk: vv for kk, vv in v.items()} for k, v in results.items()}}
        _write_atomic(args.json, json.dumps(payload, indent=2, default=str) + "\n")
    return 0 if all(r["ok"] for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
