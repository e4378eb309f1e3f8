"""Mutation testing of the physics kernels, the master, the controller and the protocol codec.

Runs cosmic-ray (the ``mutation`` extra: ``pip install -e ".[mutation]"``) package by package on
a scratch copy of the repository under the output folder, never on the working tree: each mutant
is written to that copy's file on disk and the package's own targeted tests are run against it in
a fresh process (``pytest -x``), so the numba kernels are compiled from the mutated source, as
they would ship, not skipped (mutmut 3 leaves decorated functions unmutated) nor interpreted.

A mutant is *killed* when a test fails or errors, *survived* when all pass, *timeout* when the
run exceeds the per-mutant limit (a multiple of the package's unmutated run). Where a package has
more mutants than the time allows, a seeded random sample of them is run (``--sample``, ``--seed``)
and the rest are recorded as not sampled, so the score is an estimate with its standard error
(``scripts/mutation_report.py``). Results: ``<out>/<package>.sqlite`` (a cosmic-ray session,
readable by ``cr-report`` too) and ``<out>/<package>.json``. The scratch repository, the test
processes' TMPDIR (numba cache, pytest's tmp_path) live in ``<out>/repo`` and ``<out>/tmp``.

Run it niced on a shared machine: ``nice -n 10 python scripts/mutation_run.py linkage``.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import random
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from scratch_copy import copy_repository, describe

REPO = Path(__file__).resolve().parent.parent

# Replacing an arithmetic operator of float code by a bitwise one only raises a TypeError or a
# numba typing error: a mutant every test kills, at the cost of a compile. Removing a decorator
# takes away ``@njit`` (the kernel then runs interpreted, the same numbers by design) or a
# ``@dataclass``/``@property`` (everything breaks at import). Neither says anything about the
# tests, so the physics packages leave them out; the protocol codec keeps the bitwise ones.
BITWISE = r"core/ReplaceBinaryOperator_\w+_(BitOr|BitAnd|BitXor|LShift|RShift)$"
FLOAT_CODE_EXCLUDES = (BITWISE, r"core/RemoveDecorator$")


@dataclass(frozen=True)
class Package:
    """One unit of the mutation run: the source it mutates and the tests that exercise it, in
    the order they run (``pytest -x`` stops at the first failure: the quick, targeted tests
    first, the property tests, which take longest, last).

    ``modules`` entries are a path, or ``path::name,name`` to mutate only those functions,
    methods (``Class.method``) or classes of the file; ``tests`` entries a file or a pytest
    node id (``path::test``).
    """

    modules: tuple[str, ...]
    tests: tuple[str, ...]
    sample: int | None = None
    exclude_operators: tuple[str, ...] = FLOAT_CODE_EXCLUDES
    env: dict[str, str] = field(default_factory=dict)


EXCHANGE = ("Component.bind,Component.set_values,Component.check_finite,"
            "ModelComponent.set_values,ModelComponent.exit_initialization,ModelComponent.bind,"
            "ModelComponent.write_inputs,ModelComponent.read_outputs,ModelComponent.do_step,"
            "FmuComponent.set_values,FmuComponent.bind,FmuComponent.write_inputs,"
            "FmuComponent.read_outputs,FmuComponent.do_step,FmuComponent._write_strings,"
            "FmuComponent._read_strings")

# Each package's tests: its pins and the tests that killed its survivors first (quick,
# targeted), the property tests last (they take longest).
LINKAGE_TESTS = ("tests/test_pins_linkage.py", "tests/test_linkage_mutants.py",
                 "tests/test_linkage.py", "tests/test_linkage_model.py",
                 "tests/test_properties_linkage.py")
BLDC_TESTS = ("tests/test_pins_bldc.py", "tests/test_bldc_mutants.py", "tests/test_bldc.py",
              "tests/test_properties_bldc.py")
PROPELLER_TESTS = ("tests/test_pins_propeller.py", "tests/test_propeller_mutants.py",
                   "tests/test_propeller_kernel.py", "tests/test_propeller.py",
                   "tests/test_propeller_model.py", "tests/test_propeller_speedup.py",
                   "tests/test_perf_equivalence.py::"
                   "test_opt_in_resolve_tolerance_reuses_the_solution_within_its_error_bound",
                   "tests/test_properties_propeller.py")
MASTER_TESTS = ("tests/test_pins_master.py", "tests/test_master_mutants.py", "tests/test_master.py",
                "tests/test_properties_master.py", "tests/test_master_edges.py")
CONTROLLER_TESTS = ("tests/test_pins_controller.py", "tests/test_controller_mutants.py",
                    "tests/test_controller_pid.py", "tests/test_controller_speed.py",
                    "tests/test_controller_pitch.py", "tests/test_controller_samples.py")

PACKAGES: dict[str, Package] = {
    "linkage": Package(
        modules=tuple(f"ccpp_cosim/linkage/{name}.py" for name in (
            "polynomial", "kinematics", "blades", "actuator", "feedback", "settings", "stepping")),
        tests=LINKAGE_TESTS, sample=60),
    "bldc": Package(
        modules=tuple(f"ccpp_cosim/bldc/{name}.py" for name in (
            "amplifier", "average", "commutation", "first_order", "hall", "layout", "mechanics",
            "motor", "parameters", "phases", "step", "switching")),
        tests=BLDC_TESTS, sample=60),
    "propeller": Package(
        modules=tuple(f"ccpp_cosim/propeller/{name}.py" for name in (
            "sections", "elements", "airfoil", "pitt_peters", "step_kernel")),
        tests=PROPELLER_TESTS, sample=50),
    "master": Package(
        modules=("ccpp_cosim/master/graph.py", "ccpp_cosim/master/runner.py",
                 f"ccpp_cosim/master/components.py::{EXCHANGE}"),
        tests=MASTER_TESTS, sample=80),
    "controller": Package(
        modules=tuple(f"ccpp_cosim/controller/{name}.py" for name in (
            "pid", "speed_loop", "pitch_loop", "samples")),
        tests=CONTROLLER_TESTS, sample=80),
    "protocol": Package(
        modules=("ccpp_cosim/hw/protocol.py",),
        tests=("tests/test_pins_protocol.py", "tests/test_hw_protocol.py", "tests/test_properties_protocol.py"),
        sample=120,
        exclude_operators=(r"core/RemoveDecorator$",)),
    # Issue #19's one-call steps alone (their packages' tests), to sample the rewrite apart
    # from the modules it left unchanged.
    "linkage-step": Package(modules=("ccpp_cosim/linkage/stepping.py",), tests=LINKAGE_TESTS,
                            sample=25),
    "bldc-step": Package(modules=("ccpp_cosim/bldc/step.py",), tests=BLDC_TESTS, sample=25),
    "propeller-step": Package(modules=("ccpp_cosim/propeller/step_kernel.py",),
                              tests=PROPELLER_TESTS, sample=25),
    "controller-step": Package(modules=("ccpp_cosim/controller/samples.py",),
                               tests=CONTROLLER_TESTS, sample=25),
    "master-step": Package(
        modules=("ccpp_cosim/master/native_step.py", "ccpp_cosim/master/finite.py"),
        tests=(*MASTER_TESTS, "tests/test_master_stepper.py"), sample=25),
    "vehicle-step": Package(modules=("ccpp_cosim/vehicle/stepping.py",),
                            tests=("tests/test_vehicle_mutants.py",
                                   "tests/test_closed_loop_vehicle.py"), sample=20),
}


class MutationRunError(Exception):
    """A problem the run reports in one line and stops on."""


def say(message: str) -> None:
    print(message, flush=True)


def _definition_lines(path: Path, names: set[str]) -> list[tuple[int, int]]:
    """Line ranges of the named functions, ``Class.method``s or classes of one file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: dict[str, tuple[int, int]] = {}

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                qualified = prefix + node.name
                found[qualified] = (node.lineno, node.end_lineno or node.lineno)
                if isinstance(node, ast.ClassDef):
                    visit(node.body, qualified + ".")

    visit(tree.body, "")
    missing = names - found.keys()
    if missing:
        raise MutationRunError(f"{path.name} has no definition named {', '.join(sorted(missing))}")
    return [found[name] for name in sorted(names)]


def annotation_spans(path: Path) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) (line, column) of every type annotation in one file. The mutated modules use
    ``from __future__ import annotations``: annotations are never evaluated, so a mutant inside
    one (``int | None`` to ``int % None``) cannot change anything."""
    spans = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        found = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            arguments = node.args
            found = [a.annotation for a in (*arguments.posonlyargs, *arguments.args,
                                            *arguments.kwonlyargs, arguments.vararg,
                                            arguments.kwarg) if a is not None]
            found.append(node.returns)
        elif isinstance(node, ast.AnnAssign):
            found = [node.annotation]
        spans += [((a.lineno, a.col_offset), (a.end_lineno, a.end_col_offset))
                  for a in found if a is not None]
    return spans


def module_selection(package: Package, root: Path) -> dict[str, list[tuple[int, int]] | None]:
    """Each mutated file (relative path) with the line ranges to mutate (None: the whole file)."""
    selection: dict[str, list[tuple[int, int]] | None] = {}
    for entry in package.modules:
        path, _, names = entry.partition("::")
        if not (root / path).is_file():
            raise MutationRunError(f"module {path} does not exist")
        selection[path] = _definition_lines(root / path, set(names.split(","))) if names else None
    return selection


def source_hash(root: Path, paths: list[str]) -> str:
    digest = hashlib.sha256()
    for path in sorted(paths):
        digest.update(path.encode())
        digest.update((root / path).read_bytes())
    return digest.hexdigest()[:16]


def test_command(package: Package, root: Path) -> str:
    tests = [test for test in package.tests if (root / test.partition("::")[0]).is_file()]
    if not tests:
        raise MutationRunError(f"none of the tests {', '.join(package.tests)} exists")
    return shlex.join([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                       "-o", "addopts=", *tests])


def ordered(items: list) -> list:
    """Work items in a reproducible order (cosmic-ray's job ids are random)."""
    def key(item):
        mutation = item.mutations[0]
        return (str(mutation.module_path), tuple(mutation.start_pos), mutation.operator_name,
                mutation.occurrence)
    return sorted(items, key=key)


def initialise(name: str, package: Package, session: Path, root: Path, sample: int | None,
               seed: int) -> dict:
    """Make the session: every mutant, then the excluded operators, lines and the sample skipped."""
    import re

    from cosmic_ray.commands import init
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    selection = module_selection(package, root)
    excluded = re.compile("|".join(f"(?:{pattern})" for pattern in package.exclude_operators) or "$^")
    if session.exists():
        session.unlink()
    previous_cwd = Path.cwd()
    os.chdir(root)                     # the relative module paths are the copy's, not the tree's
    try:
        with use_db(str(session), WorkDB.Mode.create) as db:
            init([Path(path) for path in selection], db, {})
    finally:
        os.chdir(previous_cwd)
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = ordered(list(db.pending_work_items))
        skipped: dict[str, list[str]] = {"excluded operator": [], "outside the selected definitions": [],
                                         "inside a type annotation": []}
        annotations = {path: annotation_spans(root / path) for path in selection}
        candidates = []
        for item in items:
            mutation = item.mutations[0]
            ranges = selection[str(mutation.module_path)]
            line = mutation.start_pos[0]
            position = tuple(mutation.start_pos)
            if excluded.match(mutation.operator_name):
                skipped["excluded operator"].append(item.job_id)
            elif ranges is not None and not any(first <= line <= last for first, last in ranges):
                skipped["outside the selected definitions"].append(item.job_id)
            elif any(start <= position < end for start, end in annotations[str(mutation.module_path)]):
                skipped["inside a type annotation"].append(item.job_id)
            else:
                candidates.append(item.job_id)
        # A seeded shuffle: any prefix of the run order is itself a random sample, so a run cut
        # short by --max-minutes still estimates the score without bias.
        count = len(candidates) if sample is None else min(sample, len(candidates))
        chosen = random.Random(seed).sample(candidates, count)
        unsampled = set(candidates) - set(chosen)
        if unsampled:
            skipped[f"not in the sample (seed {seed})"] = [job for job in candidates if job in unsampled]
        for reason, jobs in skipped.items():
            if jobs:
                db.set_multiple_results(jobs, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output=reason))
    return {
        "package": name,
        "modules": list(package.modules),
        "mutants": len(items),
        "candidates": len(candidates),
        "sampled": len(chosen),
        "sample": sample,
        "seed": seed,
        "order": chosen,
        "source_hash": source_hash(root, list(selection)),
    }


def baseline(command: str, root: Path, env: dict[str, str]) -> float:
    """Seconds of one run of the tests on unmutated code; fails if they do not pass."""
    started = time.monotonic()
    result = subprocess.run(shlex.split(command), cwd=root, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        tail = (result.stdout.strip().splitlines() or ["(no output)"])[-1]
        raise MutationRunError(f"the tests fail on unmutated code: {tail}")
    return time.monotonic() - started


def run_package(name: str, package: Package, args: argparse.Namespace, out: Path, root: Path) -> None:
    from cosmic_ray.mutating import mutate_and_test
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome

    session = out / f"{name}.sqlite"
    meta_path = out / f"{name}.json"
    command = test_command(package, root)
    # Bounds-checked kernels: numba indexes without checks, so a mutant that shifts a workspace
    # slice (an empty or misplaced view) would read the neighbouring memory and survive.
    env = dict(os.environ, TMPDIR=str(out / "tmp"), NUMBA_BOUNDSCHECK="1", **package.env)
    if args.survivors or args.resume:
        if not session.exists() or not meta_path.exists():
            raise MutationRunError(f"no earlier session of {name} in {out}")
        meta = json.loads(meta_path.read_text())
        source = meta.get("source", "working tree")
        if source != "working tree":
            # the session's own source, with the working tree's pins (the tests a review adds)
            say(f"[{name}] copying the session's {source} with the working tree's "
                "tests/test_pins_*.py and tests/test_*_mutants.py")
            copy_repository(root, source, pins_from_working_tree=True)
            command = test_command(package, root)
        now = source_hash(root, list(module_selection(package, root)))
        if meta["source_hash"] != now:
            raise MutationRunError(f"the source of {name} changed since its session was made; run it afresh")
    else:
        sample = package.sample if args.sample is None else (args.sample or None)
        meta = initialise(name, package, session, root, sample, args.seed)
        meta["source"] = args.source

    say(f"[{name}] {meta['mutants']} mutants, {meta['candidates']} after exclusions, "
        f"{meta['sampled']} to run; tests: {command.split(' -o addopts= ')[-1]}")
    if args.dry_run:
        meta_path.write_text(json.dumps(meta, indent=1))
        return
    seconds = baseline(command, root, env)
    timeout = max(args.min_timeout, args.timeout_factor * seconds)
    say(f"[{name}] unmutated tests pass in {seconds:.1f} s; timeout per mutant {timeout:.0f} s")
    meta.update(test_command=command, baseline_s=round(seconds, 2), timeout_s=round(timeout, 1))
    meta_path.write_text(json.dumps(meta, indent=1))

    previous_cwd = Path.cwd()
    os.chdir(root)
    saved_environ = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    deadline = time.monotonic() + 60 * args.max_minutes if args.max_minutes else None
    try:
        with use_db(str(session), WorkDB.Mode.open) as db:
            if args.survivors:
                todo = [item for item, result in db.completed_work_items
                        if result.test_outcome == TestOutcome.SURVIVED]
            else:
                pending = {item.job_id: item for item in db.pending_work_items}
                todo = [pending[job] for job in meta["order"] if job in pending]
            started = time.monotonic()
            for index, item in enumerate(todo, 1):
                if deadline is not None and time.monotonic() > deadline:
                    say(f"[{name}] time budget of {args.max_minutes} min spent; "
                        f"{len(todo) - index + 1} left (--resume continues)")
                    break
                mutation = item.mutations[0]
                t0 = time.monotonic()
                result = mutate_and_test(item.mutations, command, timeout)
                db.set_result(item.job_id, result)
                took = time.monotonic() - t0
                outcome = "timeout" if result.output == "timeout" else (result.test_outcome or result.worker_outcome).value
                eta = (time.monotonic() - started) / index * (len(todo) - index)
                say(f"[{name} {index}/{len(todo)}] {outcome:9} {mutation.module_path}:{mutation.start_pos[0]} "
                    f"{mutation.operator_name.removeprefix('core/')} ({took:.1f} s, {eta / 60:.0f} min left)")
    finally:
        os.environ.clear()
        os.environ.update(saved_environ)
        os.chdir(previous_cwd)
        meta_path.write_text(json.dumps(meta, indent=1))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description="Mutation testing (cosmic-ray) per package on a scratch copy of the repository.",
        epilog="Packages: " + ", ".join(PACKAGES) + ". Score: python scripts/mutation_report.py")
    parser.add_argument("packages", nargs="*", metavar="PACKAGE", help="packages to run (default: all)")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "mutation",
                        help="results folder (default: out/mutation)")
    parser.add_argument("--sample", type=int, default=None,
                        help="mutants per package to run, a seeded random sample (0: all; default: the package's)")
    parser.add_argument("--seed", type=int, default=21, help="seed of the sample (default: 21)")
    parser.add_argument("--timeout-factor", type=float, default=3.0,
                        help="per-mutant timeout as a multiple of the unmutated run (default: 3)")
    parser.add_argument("--min-timeout", type=float, default=30.0, help="smallest per-mutant timeout, s (default: 30)")
    parser.add_argument("--max-minutes", type=float, default=None, help="time budget per package, minutes")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="run the mutants an earlier session left pending")
    mode.add_argument("--survivors", action="store_true",
                      help="run again only the mutants that survived the earlier session (after adding tests)")
    parser.add_argument("--commit", metavar="REV", default=None,
                        help="mutate a copy of this commit (default: a copy of the working tree)")
    parser.add_argument("--dry-run", action="store_true", help="make the sessions and count the mutants, run none")
    parser.add_argument("--list", action="store_true", help="list the packages, their modules and tests, and stop")
    args = parser.parse_args(argv)
    unknown = [name for name in args.packages if name not in PACKAGES]
    if unknown:
        parser.error(f"unknown package {', '.join(unknown)} (known: {', '.join(PACKAGES)})")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    names = args.packages or list(PACKAGES)
    if args.list:
        for name in names:
            package = PACKAGES[name]
            say(f"{name}: sample {package.sample or 'all'}\n  mutates " + "\n          ".join(package.modules)
                + "\n  tests   " + " ".join(package.tests))
        return 0
    try:
        import cosmic_ray  # noqa: F401
    except ImportError:
        print('error: cosmic-ray is not installed (pip install -e ".[mutation]")', file=sys.stderr)
        return 2
    out = args.out.resolve()
    root = out / "repo"
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "tmp").mkdir(exist_ok=True)
        args.source = describe(args.commit)
        say(f"copying the {args.source} to {root}")
        copy_repository(root, args.commit)
        for name in names:
            run_package(name, PACKAGES[name], args, out, root)
    except (MutationRunError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted; the finished mutants are kept (--resume continues)", file=sys.stderr)
        return 130
    say(f"done; score: python scripts/mutation_report.py --out {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
