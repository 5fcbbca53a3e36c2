"""Kill trials of the project's writers: the machinery of test_writer_kills.py, also a script.

Each trial starts a real child process that writes (an atomic file, a DEM run, a sweep, a loop
report), kills it by PID (SIGKILL, or SIGINT where a user presses Ctrl-C) at a random instant or
at a chosen point inside the rename window (``dragline_sim.files._fault_hook``), reruns it,
and checks the outcome against the uninterrupted result: the same bytes, or a clear refusal.
Never silent loss.

    python test/faults/kill_trials.py --trials 50      # prints the table of docs/reliability.md

The reference for every check is an uninterrupted run of the same command (or, for the atomic
file, the two contents the child alternates between).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
PYTHON = sys.executable

# A DEM scenario of 60 spheres settling in a box: about 2 s a run on one thread once compiled,
# 401 time-series rows and a checkpoint every 500 steps, so most kills land between the two.
DEM_SCENARIO = """
[simulation]
name = "tiny"
steps = 20000
output_every = 50
snapshot_every = 0
checkpoint_every = 500
threads = 1
seed = 2

[particles]
source = "random"
count = 60
density_kg_per_m3 = 2500.0
size = { kind = "uniform", r_min_m = 0.003, r_max_m = 0.004 }
region_lo_m = [0.0, 0.0, 0.0]
region_hi_m = [0.04, 0.04, 0.06]

[contact.ball]
normal_stiffness = 1.0e4
friction = 0.4
normal_damping_ratio = 0.3

[box]
lo_m = [0.0, 0.0, 0.0]
hi_m = [0.04, 0.04, 0.2]
"""


@dataclass
class Tally:
    """Kills tried and survived (the rerun gave the uninterrupted result) per writer."""

    tried: dict[str, int] = field(default_factory=dict)
    survived: dict[str, int] = field(default_factory=dict)

    def add(self, writer: str, survived: bool) -> None:
        self.tried[writer] = self.tried.get(writer, 0) + 1
        self.survived[writer] = self.survived.get(writer, 0) + int(survived)


def _child(code: str, **popen) -> subprocess.Popen:
    """A child Python process running ``code``, in its own session (a kill of the group takes
    any worker processes with it)."""
    return subprocess.Popen(
        [PYTHON, "-c", textwrap.dedent(code)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        **popen,
    )


def _kill_after(proc: subprocess.Popen, delay_s: float, sig: int = signal.SIGKILL) -> bool:
    """Send ``sig`` to the child's group after ``delay_s`` unless it ended first; True if it
    was killed (or interrupted) before it ended by itself."""
    try:
        proc.wait(timeout=delay_s)
        return False
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        return False
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    return True


def _kill_at_rows(proc: subprocess.Popen, series: Path, rows: int) -> None:
    """SIGKILL the child as soon as ``series`` holds ``rows`` lines (or when it ends)."""
    deadline = time.monotonic() + 600
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            if series.read_bytes().count(b"\n") >= rows:
                break
        except FileNotFoundError:
            pass
        time.sleep(0.005)
    _kill_after(proc, 0.0)


# --- whole files ------------------------------------------------------------------------------


def atomic_file_trials(folder: Path, trials: int, tally: Tally, rng: random.Random) -> None:
    """A child rewrites one file over and over with two alternating contents (2 MB each);
    killed at a random instant, the file holds one of them whole."""
    path = folder / "figures.json"
    a, b = "A" * 2_000_000 + "\n", "B" * 1_000_000 + "\n"
    path.write_text(a)
    code = f"""
        from dragline_sim.files import write_text
        a, b = {a[:1]!r} * 2_000_000 + "\\n", {b[:1]!r} * 1_000_000 + "\\n"
        k = 0
        while True:
            write_text({str(path)!r}, b if k % 2 == 0 else a)
            k += 1
        """
    for _ in range(trials):
        proc = _child(code)
        killed = _kill_after(proc, rng.uniform(0.2, 0.8))
        content = path.read_text()
        tally.add("atomic file, random instant", killed and content in (a, b))


def rename_window_trials(folder: Path, tally: Tally) -> None:
    """A child writes a file once and kills itself inside the rename window: before the rename
    the old file is whole, after it the new one is."""
    for stage, expect_new in (("written", False), ("renamed", True)):
        path = folder / f"summary-{stage}.json"
        old, new = '{"old": true}\n', '{"new": true}\n'
        path.write_text(old)
        code = f"""
            import os, signal
            import dragline_sim.files as files
            def hook(stage, path):
                if stage == {stage!r}:
                    os.kill(os.getpid(), signal.SIGKILL)
            files._fault_hook = hook
            files.write_text({str(path)!r}, {new!r})
            """
        proc = _child(code)
        proc.wait(timeout=60)
        content = path.read_text()
        stray = [p for p in folder.glob(f".{path.name}.*")]
        ok = proc.returncode == -signal.SIGKILL and content == (new if expect_new else old)
        when = "before" if stage == "written" else "after"
        tally.add(f"atomic file, inside the rename window ({when} the rename)", ok)
        for p in stray:  # a temporary file a kill left: never read, harmless
            p.unlink()


# --- a DEM run and its resumes ----------------------------------------------------------------


def _dem_command(scenario: Path, out: Path, hook_stage: str | None = None) -> str:
    """`dragline sim run` in a child; with ``hook_stage``, the child kills itself at that stage
    of the rename window of timeseries.csv (only a resume rewrites it)."""
    lines = ["import os, signal, sys"]
    if hook_stage:
        lines += [
            "import dragline_sim.files as files",
            "def hook(stage, path):",
            f"    if stage == {hook_stage!r} and path.name == 'timeseries.csv':",
            "        os.kill(os.getpid(), signal.SIGKILL)",
            "files._fault_hook = hook",
        ]
    lines += [
        "from dragline_sim.cli import main",
        f"sys.exit(main(['run', {str(scenario)!r}, '--out', {str(out)!r}, '--no-progress']))",
    ]
    return "\n".join(lines)


def dem_reference(folder: Path) -> tuple[Path, bytes]:
    """The scenario file and the uninterrupted run's time series."""
    scenario = folder / "tiny.toml"
    scenario.write_text(DEM_SCENARIO)
    out = folder / "reference"
    proc = _child(_dem_command(scenario, out))
    _, err = proc.communicate(timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(f"the reference DEM run failed: {err.decode()[-2000:]}")
    return scenario, (out / "tiny" / "timeseries.csv").read_bytes()


def _same_final_state(a: Path, b: Path) -> bool:
    import numpy as np

    from dragline_sim.dem.engine import Simulation

    x, y = Simulation.load_checkpoint(a), Simulation.load_checkpoint(b)
    return x.step_count == y.step_count and np.array_equal(x.position, y.position) and (
        np.array_equal(x.velocity, y.velocity)
    )


def dem_random_kill_trials(
    folder: Path, scenario: Path, reference: bytes, runs: int, tally: Tally, rng: random.Random,
    kills_per_run: int = 6,
) -> None:
    """Each of ``runs`` runs is killed ``kills_per_run`` times at random instants (each kill
    of a resume of the one before), then resumed to its end: its time series and final state
    equal the uninterrupted run's. The instants are drawn over the uninterrupted run's own
    wall time (start-up included), so kills land before, during and after the first rows."""
    started = time.monotonic()
    _child(_dem_command(scenario, folder / "timing")).wait(timeout=900)
    span = time.monotonic() - started
    for run in range(runs):
        out = folder / f"killed-{run}"
        kills = 0
        for _attempt in range(kills_per_run):
            proc = _child(_dem_command(scenario, out))
            kills += _kill_after(proc, rng.uniform(0.1, 1.0) * span)
        final = _child(_dem_command(scenario, out))
        final.wait(timeout=900)
        series = (out / "tiny" / "timeseries.csv").read_bytes()
        ok = final.returncode == 0 and series == reference and _same_final_state(
            out / "tiny" / "checkpoint.npz", folder / "reference" / "tiny" / "checkpoint.npz"
        )
        for _ in range(kills):
            tally.add("DEM run (timeseries.csv, checkpoint.npz), random instant", ok)


def dem_resume_rewrite_trials(
    folder: Path, scenario: Path, reference: bytes, trials: int, tally: Tally, rng: random.Random
) -> None:
    """The fault of the issue: a kill while a resume cuts the rows after its checkpoint out of
    timeseries.csv (before and after the rename). The next resume ends as the uninterrupted
    run, with the same bytes (no row lost, no line ending changed)."""
    for trial in range(trials):
        stage = ("written", "renamed")[trial % 2]
        out = folder / f"rewrite-{trial}"
        first = _child(_dem_command(scenario, out))
        _kill_at_rows(first, out / "tiny" / "timeseries.csv", rng.randint(13, 380))
        resume = _child(_dem_command(scenario, out, hook_stage=stage))
        resume.wait(timeout=600)
        fired = resume.returncode == -signal.SIGKILL
        final = _child(_dem_command(scenario, out))
        final.wait(timeout=600)
        series = (out / "tiny" / "timeseries.csv").read_bytes()
        ok = final.returncode == 0 and series == reference and b"\r" not in series
        if fired:
            when = "before" if stage == "written" else "after"
            tally.add(f"DEM resume's rewrite of timeseries.csv, {when} its rename", ok)


# --- a sweep ----------------------------------------------------------------------------------


def slow_square(key: str, x: int, sleep_s: float) -> dict:
    """A sweep task: ``x * x`` after ``sleep_s`` seconds."""
    time.sleep(sleep_s)
    return {"square": x * x}


def _sweep_command(results: Path, n: int) -> str:
    return f"""
        import sys
        sys.path.insert(0, {str(HERE)!r})
        from kill_trials import slow_square
        from dragline_sim.sweep import Task, run_sweep
        tasks = [Task(f"k{{i}}", {{"key": f"k{{i}}", "x": i, "sleep_s": 0.04}}) for i in range({n})]
        run_sweep(slow_square, tasks, {str(results)!r}, workers=1, progress=False)
        """


def sweep_trials(
    folder: Path, runs: int, sig: int, tally: Tally, rng: random.Random, n: int = 60
) -> None:
    """A sweep of ``n`` tasks killed (or interrupted) at random instants and rerun until it ends:
    every task finished exactly once, with its value, and every line of the file parses."""
    from dragline_sim.sweep import load_results

    name = "SIGKILL" if sig == signal.SIGKILL else "SIGINT"
    for run in range(runs):
        results = folder / f"sweep-{name}-{run}.jsonl"
        kills = 0
        for _attempt in range(60):
            proc = _child(_sweep_command(results, n))
            if not _kill_after(proc, rng.uniform(0.4, 1.5), sig):
                break
            kills += 1
        records = load_results(results, include_failed=True)
        keys = [r["key"] for r in records]
        ok = (
            proc.returncode == 0
            and sorted(keys) == sorted(f"k{i}" for i in range(n))
            and all(r["result"]["square"] == int(r["key"][1:]) ** 2 for r in records)
            and all(json.loads(line) for line in results.read_text().splitlines())
        )
        for _ in range(kills):
            tally.add(f"sweep results (JSON Lines), {name} at a random instant", ok)


# --- the loop ---------------------------------------------------------------------------------


def _loop_command(out: Path) -> str:
    dataset = REPO / "scenarios" / "measured" / "newlands_payloads"
    return f"""
        import sys
        from dragline_sim.loop.cli import main
        sys.exit(main(["run", {str(dataset)!r}, "--out", {str(out)!r}]))
        """


def loop_sigint_trials(folder: Path, trials: int, tally: Tally, rng: random.Random) -> None:
    """`dragline loop run` interrupted by Ctrl-C at a random instant, then rerun: the report's
    figures equal an uninterrupted run's, and no file of it is torn."""
    reference = folder / "loop-reference"
    proc = _child(_loop_command(reference))
    proc.communicate(timeout=600)
    expected = json.loads((reference / "figures.json").read_text())
    for trial in range(trials):
        out = folder / f"loop-{trial}"
        interrupted = _kill_after(_child(_loop_command(out)), rng.uniform(0.5, 3.5), signal.SIGINT)
        torn = False
        for existing in out.glob("*.json"):
            try:
                json.loads(existing.read_text())
            except ValueError:
                torn = True
        rerun = _child(_loop_command(out))
        rerun.communicate(timeout=600)
        figures = json.loads((out / "figures.json").read_text())
        if interrupted:
            tally.add("loop report (figures.json, report.md, plots), SIGINT", (
                rerun.returncode == 0 and not torn and figures == expected
            ))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=20, help="kills per writer (default 20)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    tally = Tally()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        atomic_file_trials(folder, args.trials, tally, rng)
        for _ in range(max(1, args.trials // 2)):
            rename_window_trials(folder, tally)
        scenario, reference = dem_reference(folder)
        dem_random_kill_trials(folder, scenario, reference, max(1, args.trials // 4), tally, rng)
        dem_resume_rewrite_trials(folder, scenario, reference, args.trials, tally, rng)
        sweep_trials(folder, max(1, args.trials // 5), signal.SIGKILL, tally, rng)
        sweep_trials(folder, max(1, args.trials // 5), signal.SIGINT, tally, rng)
        loop_sigint_trials(folder, args.trials, tally, rng)
    print("| writer and fault | kills tried | survived |")
    print("|---|---|---|")
    for writer, tried in tally.tried.items():
        print(f"| {writer} | {tried} | {tally.survived[writer]} |")
    return 0 if tally.tried == tally.survived else 1


if __name__ == "__main__":
    sys.exit(main())
