"""The mutation score per package from the sessions of ``scripts/mutation_run.py``.

For each package: the mutants cosmic-ray made, how many were run (a seeded sample where the
package is big), and of those killed (a test failed; *errors*: of which the mutant did not even
import or compile), timeout, survived, and the score (killed + timeout) / run with its standard
error where the run is a sample. A survivor whose id appears in ``docs/mutation.md`` (the review
of the survivors: equivalent, or not worth a test, and why) is counted as *reviewed*.

``--survivors`` lists each survivor with its id and the changed line, for that review.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
REVIEW = REPO / "docs" / "mutation.md"


@dataclass
class Score:
    package: str
    mutants: int
    candidates: int
    run: int = 0
    killed: int = 0
    errors: int = 0
    timeout: int = 0
    survived: int = 0
    reviewed: int = 0
    pending: int = 0
    sampled: bool = False
    source: str = "working tree"

    @property
    def score(self) -> float:
        return (self.killed + self.timeout) / self.run if self.run else math.nan

    @property
    def standard_error(self) -> float:
        """Binomial standard error of the score as an estimate from a sample (0 for a full run)."""
        if not self.run or not self.sampled:
            return 0.0
        p = self.score
        finite = 1 - self.run / self.candidates if self.candidates else 0.0
        return math.sqrt(p * (1 - p) / self.run * finite)


def mutant_id(item) -> str:
    mutation = item.mutations[0]
    line, column = mutation.start_pos
    return f"{mutation.module_path}:{line}:{column} {mutation.operator_name.removeprefix('core/')}#{mutation.occurrence}"


def changed_lines(diff: str | None) -> str:
    lines = [line for line in (diff or "").splitlines()
             if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    return " | ".join(line[0] + " " + line[1:].strip() for line in lines)


def killing_test(output: str | None) -> str:
    """The first test a killed mutant failed (pytest's FAILED/ERROR line), or what ended it."""
    for line in (output or "").splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" ", 1)[1].split(" - ")[0]
    return (output or "").strip().splitlines()[-1] if output else "?"


def is_error(output: str | None) -> bool:
    """A killed mutant whose tests errored (import, collection, numba typing) without one failing."""
    summary = (output or "").strip().splitlines()[-1:] or [""]
    return "error" in summary[0] and "failed" not in summary[0]


def reviewed_ids() -> set[str]:
    if not REVIEW.is_file():
        return set()
    return set(re.findall(r"`([^`]+\S#\d+)`", REVIEW.read_text(encoding="utf-8")))


def load(out: Path, package: str):
    from cosmic_ray.work_db import WorkDB, use_db

    session = out / f"{package}.sqlite"
    meta_path = out / f"{package}.json"
    if not session.is_file() or not meta_path.is_file():
        raise FileNotFoundError(f"no session of {package} in {out} (run scripts/mutation_run.py {package})")
    meta = json.loads(meta_path.read_text())
    with use_db(str(session), WorkDB.Mode.open) as db:
        completed = list(db.completed_work_items)
        total = db.num_work_items
    return meta, completed, total


def score_of(package: str, meta: dict, completed: list, total: int,
             reviewed: set[str]) -> tuple[Score, list, list]:
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    source = meta.get("source", "working tree").removeprefix("commit ")
    score = Score(package, mutants=total, candidates=meta["candidates"],
                  sampled=meta["sampled"] < meta["candidates"],
                  source=source[:7] if source != "working tree" else source)
    survivors, killed = [], []
    done = 0
    for item, result in completed:
        if result.worker_outcome == WorkerOutcome.SKIPPED:
            continue
        done += 1
        if result.worker_outcome != WorkerOutcome.NORMAL:
            continue  # a mutant cosmic-ray could not apply: neither killed nor survived
        score.run += 1
        if result.output == "timeout":
            score.timeout += 1
        elif result.test_outcome == TestOutcome.SURVIVED:
            score.survived += 1
            survivors.append((item, result))
            score.reviewed += mutant_id(item) in reviewed
        else:
            score.killed += 1
            score.errors += is_error(result.output)
            killed.append((item, result))
    score.pending = meta["sampled"] - done
    return score, survivors, killed


def table(scores: list[Score], markdown: bool) -> str:
    header = ("package", "source", "mutants", "after exclusions", "run", "killed", "(errors)",
              "timeout", "survived", "reviewed", "not run", "score")
    rows = []
    for s in scores:
        value = "—" if not s.run else f"{100 * s.score:.0f} %"
        if s.standard_error:
            value += f" ± {100 * s.standard_error:.0f}"
        rows.append((s.package, s.source, str(s.mutants), str(s.candidates), str(s.run),
                     str(s.killed), str(s.errors), str(s.timeout), str(s.survived), str(s.reviewed),
                     str(s.pending), value))
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
        return "\n".join(lines)
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip()
                     for row in (header, *rows))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Mutation score per package from scripts/mutation_run.py's sessions.")
    parser.add_argument("packages", nargs="*", metavar="PACKAGE", help="packages (default: every session in --out)")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "mutation",
                        help="results folder of mutation_run.py (default: out/mutation)")
    parser.add_argument("--survivors", action="store_true", help="list every survivor with its id and change")
    parser.add_argument("--unreviewed", action="store_true",
                        help="list only the survivors docs/mutation.md does not account for")
    parser.add_argument("--killed", action="store_true",
                        help="list every killed mutant with the test that killed it")
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = parser.parse_args(argv)
    packages = args.packages or sorted(path.stem for path in args.out.glob("*.json"))
    if not packages:
        print(f"error: no mutation session in {args.out} (run scripts/mutation_run.py first)", file=sys.stderr)
        return 1
    try:
        import cosmic_ray  # noqa: F401
    except ImportError:
        print('error: cosmic-ray is not installed (pip install -e ".[mutation]")', file=sys.stderr)
        return 2
    reviewed = reviewed_ids()
    scores = []
    listing = []
    for package in packages:
        try:
            meta, completed, total = load(args.out, package)
        except (FileNotFoundError, OSError, ValueError, KeyError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 1
        score, survivors, killed = score_of(package, meta, completed, total, reviewed)
        scores.append(score)
        if score.sampled:
            listing.append(f"{package}: sample of {meta['sampled']} of {meta['candidates']} mutants (seed {meta['seed']})")
        if args.killed:
            listing += [f"  killed     `{mutant_id(item)}`  by {killing_test(result.output)}"
                        for item, result in sorted(killed, key=lambda pair: mutant_id(pair[0]))]
        for item, result in sorted(survivors, key=lambda pair: mutant_id(pair[0])):
            ident = mutant_id(item)
            if args.survivors or (args.unreviewed and ident not in reviewed):
                listing.append(f"  {'reviewed  ' if ident in reviewed else 'UNREVIEWED'} `{ident}`  "
                               f"{changed_lines(result.diff)}")
    print(table(scores, args.markdown))
    if listing:
        print("\n" + "\n".join(listing))
    return 0


if __name__ == "__main__":
    sys.exit(main())
