"""A mutation fuzzer over the bundled problem and study files: ``python scripts/fuzz.py [--per-file N] [--seed S]
[--files NAME ...] [--mode load|build|solve] [--jobs J]``.

Each file is parsed, and mutants are made of it, one mutation each: a key removed or misspelt, a value retyped
(string, number, bool, list, table), NaN, ±inf, huge, negative or zero, an unknown key or table, swapped bounds
(lower > upper, min > max), an empty or a wrong-length array. A mutant is written to a folder of its own (its file
references made absolute, so only the mutated key is wrong) and run the way the CLI runs it, in a worker process
(killed and replaced when a mutant hangs or crashes it):

- ``load``: the problem is read (``load_problem``), a study read and its cases loaded (``read_study``,
  ``make_cases``), with ``iid-pin``'s error handling;
- ``build``: a problem is also built at 4 intervals, without compiling;
- ``solve``: ``iid-pin solve MUTANT --intervals 4 --no-compile --set solver.max_iter=3`` (studies as in load).

Outcomes: accepted (exit 0 or 1), rejected (exit 2 with one message naming the file and the mutated key or its
table), traceback (a Python traceback, a crash, a hang, or another exit code) and partial (a file left in the
mutant's folder that is not a complete HDF5 result). The same seed makes the same mutants.
"""

import argparse
import contextlib
import copy
import io
import json
import math
import os
import queue
import random
import runpy
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

from iid_pin.problem.toml_writer import dumps

MODES = ("load", "build", "solve")
PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
FILE_KEYS = {"problem": (("model", "urdf"), ("subject", "mass_from_reference")), "study": (("study", "problem"),)}
BOUND_PAIRS = (("lower", "upper"), ("min", "max"))
RETYPED = {"string": "fuzz", "integer": 3, "float": 2.5, "bool": True, "list": [1.0, 2.0], "table": {"fuzz": 1.0}}
STRUCTURAL = ("removed", "empty table", "empty array")   # mutations whose effect shows at another key
MARK = "@@fuzz@@ "
_REMOVE = object()


@dataclass(frozen=True)
class Mutation:
    """One change to a parsed file: ``path`` (keys and list indices) gets ``value`` (or is removed, or its key
    renamed to ``rename``)."""

    kind: str
    path: tuple
    value: object = None
    rename: str | None = None

    @property
    def key(self) -> str:
        """The mutated key as the readers name it: ``objective[0].p``."""
        return dotted(self.path)

    def describe(self) -> str:
        if self.rename is not None:
            return f"{self.kind}: {self.key} -> {self.rename}"
        if self.value is _REMOVE:
            return f"{self.kind}: {self.key} removed"
        return f"{self.kind}: {self.key} = {_short(self.value)}"


@dataclass
class Outcome:
    """What running one mutant gave."""

    file: str
    index: int
    mutation: Mutation
    code: int | None
    stderr: str
    leftovers: list
    category: str = ""
    why: str = ""


def dotted(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def file_kind(data: dict) -> str:
    """A study file has ``[conditions]``; every other file is a problem."""
    return "study" if "conditions" in data else "problem"


# --- mutations ---
def _nodes(value, path=()):
    yield path, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _nodes(item, path + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _nodes(item, path + (i,))


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "bool"
    return {int: "integer", float: "float", str: "string", list: "list", dict: "table"}.get(type(value), "other")


def _typos(key: str, rng: random.Random, n: int = 2) -> list[str]:
    """Misspellings of ``key``: a letter dropped, doubled, swapped with the next, replaced, or the key upper-cased."""
    out = []
    for _ in range(4 * n):
        i = rng.randrange(len(key)) if key else 0
        how = rng.choice(("drop", "double", "swap", "replace", "upper"))
        if how == "drop" and len(key) > 1:
            typo = key[:i] + key[i + 1:]
        elif how == "double":
            typo = key[:i + 1] + key[i:]
        elif how == "swap" and len(key) > 1:
            i = min(i, len(key) - 2)
            typo = key[:i] + key[i + 1] + key[i] + key[i + 2:]
        elif how == "replace":
            typo = key[:i] + rng.choice("aeiouxz_") + key[i + 1:]
        else:
            typo = key.upper()
        if typo != key and typo not in out:
            out.append(typo)
        if len(out) == n:
            break
    return out


def _value_mutations(path: tuple, value) -> list[Mutation]:
    kind = _type_name(value)
    out = [Mutation("retype", path, v) for t, v in RETYPED.items() if t != kind
           and not (kind in ("integer", "float") and t in ("integer", "float"))]
    if kind in ("integer", "float"):
        out += [Mutation("nan", path, math.nan), Mutation("inf", path, math.inf), Mutation("inf", path, -math.inf),
                Mutation("huge", path, 10 ** 18 if kind == "integer" else 1e300),
                Mutation("negative", path, -abs(value) if value else -1),
                Mutation("zero", path, 0 if kind == "integer" else 0.0)]
        if kind == "integer":
            out.append(Mutation("retype", path, float(value) + 0.5))
    elif kind == "string":
        out += [Mutation("empty", path, ""), Mutation("unknown value", path, value + "_fuzz")]
    elif kind == "bool":
        out.append(Mutation("flipped", path, not value))
    elif kind == "list":
        out.append(Mutation("empty array", path, []))
        if value:
            out += [Mutation("wrong length", path, value + [value[-1]]), Mutation("wrong length", path, value[:-1])]
    elif kind == "table":
        out += [Mutation("unknown key", path + ("fuzz_key",), 1.0),
                Mutation("unknown table", path + ("fuzz_table",), {"x": 1.0}), Mutation("empty table", path, {})]
        for low, high in BOUND_PAIRS:
            a, b = value.get(low), value.get(high)
            if _type_name(a) in ("integer", "float") and _type_name(b) in ("integer", "float") and a != b:
                out.append(Mutation("swapped bounds", path, {**value, low: max(a, b), high: min(a, b)}))
    return out


def mutations(data: dict, rng: random.Random) -> list[Mutation]:
    """Every mutation of the file's keys and values (misspellings drawn from ``rng``), in file order."""
    out = [Mutation("unknown table", ("fuzz_table",), {"x": 1.0})]
    for path, value in _nodes(data):
        if not path:
            continue
        last = path[-1]
        out.append(Mutation("removed", path, _REMOVE))
        if isinstance(last, str):
            out += [Mutation("renamed", path, rename=typo) for typo in _typos(last, rng)]
        out += _value_mutations(path, value)
    return out


def apply(data: dict, mutation: Mutation) -> dict:
    """A deep copy of ``data`` with the mutation made."""
    out = copy.deepcopy(data)
    *head, last = mutation.path
    parent = out
    for part in head:
        parent = parent[part]
    if mutation.rename is not None:
        # keep the key's place, so the reader meets the typo where it met the key
        items = list(parent.items())
        parent.clear()
        parent.update((mutation.rename if k == last else k, v) for k, v in items)
    elif mutation.value is _REMOVE:
        del parent[last]
    else:
        parent[last] = copy.deepcopy(mutation.value)
    return out


def localize(data: dict, source: Path, mutation: Mutation | None) -> dict:
    """File references made absolute (relative to ``source``), except the one the mutation changed."""
    out = copy.deepcopy(data)
    for path in FILE_KEYS[file_kind(data)]:
        if mutation is not None and mutation.path[:len(path)] == path:
            continue
        table = out.get(path[0])
        if isinstance(table, dict) and isinstance(table.get(path[1]), str):
            target = source.parent / table[path[1]]
            if target.exists():
                table[path[1]] = str(target.resolve())
    return out


def plan_file(source: Path, per_file: int, seed: int) -> tuple[dict, list[Mutation]]:
    """The parsed file and its ``per_file`` mutations (all of them when there are fewer), drawn with ``seed``."""
    data = tomllib.loads(source.read_text(encoding="utf-8"))
    rng = random.Random(f"{seed}:{source.name}")
    found = mutations(data, rng)
    chosen = found if len(found) <= per_file else rng.sample(found, per_file)
    return data, chosen


# --- running one mutant (in a worker process) ---
def _run_cli(argv: list) -> int:
    """``iid-pin ARGV`` in this process, as ``python -m iid_pin.cli`` runs it (the CLI is the top floor: the
    fuzzer drives it as a user does, without importing it)."""
    saved = sys.argv
    sys.argv = ["iid-pin", *argv]
    try:
        runpy.run_module("iid_pin.cli", run_name="__main__", alter_sys=False)
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
    finally:
        sys.argv = saved
    return 0


def _run_in_process(mode: str, path: Path, kind: str, key: str) -> int:
    """Run one mutant as the CLI would (its error handling: a UserError is one line on stderr, exit 2)."""
    from iid_pin.base.errors import UserError

    if mode == "solve" and kind == "problem":
        argv = ["solve", str(path), "--intervals", "4", "--no-compile", "-q", "-o", str(path.with_suffix(".h5"))]
        if not key.startswith("solver"):     # the cap would hide a mutation of [solver]
            argv += ["--set", "solver.max_iter=3"]
        return _run_cli(argv)
    try:
        if kind == "study":
            from iid_pin.sweep.study import make_cases, read_study

            make_cases(read_study(path))
        else:
            from iid_pin.problem.spec import load_problem

            spec = load_problem(path, intervals=4)
            if mode == "build":
                from iid_pin.problem.build import build_problem

                build_problem(replace(spec, solver=replace(spec.solver, compile=False)))
    except UserError as exc:
        print(f"iid-pin: error: {exc}", file=sys.stderr)
        return 2
    return 0


def run_one(mode: str, path: Path, kind: str, key: str = "") -> tuple[int, str]:
    """(exit code, stderr) of one mutant; an exception that escapes is a traceback on stderr, exit 1."""
    err = io.StringIO()
    here = os.getcwd()
    os.chdir(path.parent)          # stray files land in the mutant's folder, where they are seen
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = _run_in_process(mode, path, kind, key)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
            except BaseException:  # noqa: BLE001 - every escape is what we look for
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(here)
    return code, err.getvalue()


def serve(mode: str) -> int:
    """Worker loop: one JSON request per stdin line (``{"path", "kind", "key"}``), one marked JSON answer on
    stdout."""
    for line in sys.stdin:
        request = json.loads(line)
        code, stderr = run_one(mode, Path(request["path"]), request["kind"], request["key"])
        sys.__stdout__.write("\n" + MARK + json.dumps({"code": code, "stderr": stderr}) + "\n")
        sys.__stdout__.flush()
    return 0


class Worker:
    """A worker process of ``serve``; replaced when a mutant hangs or kills it."""

    def __init__(self, mode: str):
        self.mode = mode
        self.proc = None
        self.answers: queue.Queue = queue.Queue()

    def _start(self):
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH", "")]))
        self.proc = subprocess.Popen([sys.executable, "-m", "iid_pin.studies.fuzz", "--serve", self.mode],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, env=env)
        self.answers = queue.Queue()
        threading.Thread(target=self._read, args=(self.proc, self.answers), daemon=True).start()

    @staticmethod
    def _read(proc, answers):
        for line in proc.stdout:
            if line.startswith(MARK):
                answers.put(json.loads(line[len(MARK):]))
        answers.put(None)          # the process ended

    def run(self, path: Path, kind: str, key: str, timeout: float) -> tuple[int | None, str]:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.proc.stdin.write(json.dumps({"path": str(path), "kind": kind, "key": key}) + "\n")
        self.proc.stdin.flush()
        try:
            answer = self.answers.get(timeout=timeout)
        except queue.Empty:
            self.stop()
            return None, f"timeout: no answer in {timeout:g} s"
        if answer is None:
            code = self.proc.wait()
            self.proc = None
            return code, f"the worker process died (exit code {code})"
        return answer["code"], answer["stderr"]

    def stop(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


# --- classification ---
def _complete_hdf5(path: Path) -> bool:
    try:
        from iid_pin.io.hdf5 import read_result

        read_result(path)
        return True
    except Exception:  # noqa: BLE001 - any failure to read it back means it is not complete
        return False


def leftovers(folder: Path, mutant: Path) -> list[str]:
    """Files in the mutant's folder other than the mutant and a complete HDF5 result."""
    left = []
    for p in sorted(folder.rglob("*")):
        if p == mutant or p.is_dir():
            continue
        if p.suffix == ".h5" and _complete_hdf5(p):
            continue
        left.append(p.name)
    return left


def names_key(message: str, mutation: Mutation) -> bool:
    """Whether a rejection names the mutated key (or its new spelling) or a table it is in. A removed or emptied
    table or array is missed elsewhere: then any key named will do."""
    if mutation.kind in STRUCTURAL:
        return "[" in message
    keys = [p for p in mutation.path if isinstance(p, str)][-1:] + [mutation.rename] * (mutation.rename is not None)
    tables = [dotted(mutation.path[:n]) for n in range(1, len(mutation.path))]
    return any(k in message for k in keys) or any(f"[{t}" in message for t in tables)


def classify(outcome: Outcome, mutant: Path) -> Outcome:
    """Sort an outcome into accepted / rejected / traceback / partial (and say why when it is not clean)."""
    text = outcome.stderr
    if outcome.code is None or "Traceback" in text or outcome.code not in (0, 1, 2):
        outcome.category, outcome.why = "traceback", "traceback, crash or hang"
    elif outcome.leftovers:
        outcome.category, outcome.why = "partial", f"left: {', '.join(outcome.leftovers)}"
    elif outcome.code == 2:
        outcome.category = "rejected"
        errors = [line for line in text.splitlines() if line.startswith("iid-pin: error:")]
        if len(errors) != 1:
            outcome.why = f"{len(errors)} error lines"
        elif mutant.name not in errors[0]:
            outcome.why = "the message does not name the file"
        elif not names_key(errors[0], outcome.mutation):
            outcome.why = "the message does not name the key"
    else:
        outcome.category = "accepted"
    return outcome


# --- the run ---
@dataclass(frozen=True)
class Mutant:
    """One mutant written to its own folder."""

    file: str                # the stem of the file it was made of
    index: int
    mutation: Mutation
    path: Path
    kind: str                # "problem" or "study"


def write_mutants(files: list[Path], per_file: int, seed: int, workdir: Path) -> list[Mutant]:
    """Every file's mutants, each written to ``workdir/STEM/INDEX/NAME.toml``."""
    mutants = []
    for source in files:
        data, chosen = plan_file(source, per_file, seed)
        mutants += [write_mutant(source, data, m, workdir / source.stem / f"{i:04d}", i) for i, m in enumerate(chosen)]
    return mutants


def write_mutant(source: Path, data: dict, mutation: Mutation, folder: Path, index: int = 0) -> Mutant:
    """The mutant of ``source`` (parsed: ``data``) written to ``folder`` under the source's name."""
    folder.mkdir(parents=True)
    path = folder / source.name
    path.write_text(dumps(apply(localize(data, source, mutation), mutation)), encoding="utf-8")
    return Mutant(source.stem, index, mutation, path, file_kind(data))


def run_here(mutant: Mutant, mode: str = "load") -> Outcome:
    """Run one mutant in this process (for tests: no hang or crash protection) and classify it."""
    code, stderr = run_one(mode, mutant.path, mutant.kind, mutant.mutation.key)
    left = leftovers(mutant.path.parent, mutant.path)
    return classify(Outcome(mutant.file, mutant.index, mutant.mutation, code, stderr, left), mutant.path)


def fuzz(files: list[Path], per_file: int, seed: int, mode: str, jobs: int, timeout: float,
         workdir: Path, out=None) -> list[Outcome]:
    """Make and run every file's mutants on ``jobs`` workers; the outcomes, classified, in file and mutant order."""
    tasks = write_mutants(files, per_file, seed, workdir)
    pending: queue.Queue = queue.Queue()
    for task in tasks:
        pending.put(task)
    results: dict = {}
    started = time.perf_counter()

    def work():
        worker = Worker(mode)
        try:
            while True:
                try:
                    m = pending.get_nowait()
                except queue.Empty:
                    return
                code, stderr = worker.run(m.path, m.kind, m.mutation.key, timeout)
                outcome = Outcome(m.file, m.index, m.mutation, code, stderr, leftovers(m.path.parent, m.path))
                results[(m.file, m.index)] = classify(outcome, m.path)
                if out is not None and len(results) % 100 == 0:
                    print(f"  {len(results)}/{len(tasks)} mutants, {time.perf_counter() - started:.0f} s",
                          file=out, flush=True)
        finally:
            worker.stop()

    threads = [threading.Thread(target=work) for _ in range(max(1, jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return [results[(m.file, m.index)] for m in tasks]


def report(outcomes: list[Outcome], lines: int = 3) -> str:
    """The table per file and the offending mutants (tracebacks, partial files, rejections that name no key)."""
    stems = list(dict.fromkeys(o.file for o in outcomes))
    rows = ["| file | mutants | accepted | rejected | tracebacks | partial | unnamed |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    total = [0] * 6
    for stem in stems:
        mine = [o for o in outcomes if o.file == stem]
        counts = [len(mine)] + [sum(o.category == c for o in mine) for c in
                                ("accepted", "rejected", "traceback", "partial")] + \
                 [sum(o.category == "rejected" and bool(o.why) for o in mine)]
        total = [a + b for a, b in zip(total, counts)]
        rows.append(f"| {stem} | " + " | ".join(map(str, counts)) + " |")
    rows.append("| **all** | " + " | ".join(map(str, total)) + " |")
    bad = [o for o in outcomes if o.category in ("traceback", "partial") or o.why]
    if bad:
        rows += ["", f"offending mutants ({len(bad)}):"]
    for o in bad:
        text = o.stderr.strip().splitlines()
        shown = text[:lines] + (["    ...", text[-1]] if o.category == "traceback" and len(text) > lines else [])
        rows.append(f"- {o.file}#{o.index} {o.mutation.describe()} — {o.category}: {o.why}")
        rows += [f"    {line[:200]}" for line in shown]
    return "\n".join(rows)


def bundled_files(names=None) -> list[Path]:
    """The bundled problem and study files (``problems/*.toml``), or those named (by stem or path)."""
    every = sorted(PROBLEMS.glob("*.toml"))
    if not names:
        return every
    chosen = []
    for name in names:
        path = Path(name)
        match = path if path.suffix == ".toml" and path.is_file() else PROBLEMS / f"{Path(name).stem}.toml"
        if not match.is_file():
            raise SystemExit(f"fuzz: no such file: {name} (bundled: {', '.join(p.stem for p in every)})")
        chosen.append(match.resolve())
    return chosen


def main(argv=None) -> int:
    """Run the fuzzer; exit 0 when there are no tracebacks, no partial files and every rejection names its key."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-file", type=int, default=200, help="mutants per file (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--files", nargs="+", help="problem or study files (stems of problems/*.toml or paths)")
    parser.add_argument("--mode", choices=MODES, default="load")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--timeout", type=float, default=120.0, help="s per mutant before it counts as a hang")
    parser.add_argument("--keep", metavar="DIR", help="write the mutants here and keep them")
    parser.add_argument("--serve", choices=MODES, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        return serve(args.serve)
    files = bundled_files(args.files)
    started = time.perf_counter()
    if args.keep:
        workdir = Path(args.keep)
        if workdir.exists() and any(workdir.iterdir()):
            raise SystemExit(f"fuzz: {workdir} is not empty")
        workdir.mkdir(parents=True, exist_ok=True)
        outcomes = fuzz(files, args.per_file, args.seed, args.mode, args.jobs, args.timeout, workdir, sys.stdout)
    else:
        workdir = Path(tempfile.mkdtemp(prefix="iid_pin_fuzz_"))
        try:
            outcomes = fuzz(files, args.per_file, args.seed, args.mode, args.jobs, args.timeout, workdir, sys.stdout)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)
    print(f"mode {args.mode}, seed {args.seed}, {len(outcomes)} mutants of {len(files)} files, "
          f"{time.perf_counter() - started:.0f} s on {args.jobs} workers")
    print(report(outcomes))
    clean = all(o.category in ("accepted", "rejected") and not o.why for o in outcomes)
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
