"""A long fuzz campaign over the same families, seeds and mutators as the fuzz tests, outside the test
suite (not collected by pytest, not bound by CI time).

Cases are drawn from ``random.Random(f"{seed}/{family}/{index}")``, so a case is named by its family
and index and can be replayed alone (``--replay FAMILY:INDEX``). Each batch of cases runs in a fresh
child process with RLIMIT_AS set; inside it every call of a case runs under the harness (deadline,
traced peak, LVOX_MEMORY_LIMIT, address-space cap), and the parent's wall clock catches what the
child's own deadline cannot (a hang in C code) and a child killed by a signal (a crash). A hung or
crashed case is recorded and the batch goes on in a new child.

Prints per family: cases, calls, ok, lvox errors, warnings, non-lvox exceptions, hangs, memory
blow-ups, crashes, and every distinct failure (kind, type, message) with its count; the first
reproducer of each is saved under ``--out`` (the case's files, ``case.txt`` and ``repro.py``).

    python tests/fuzz/campaign.py --family all --cases 2000 --seed 1 --minutes 3
    python tests/fuzz/campaign.py --replay dicom_real:17
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import resource
import shutil
import sys
import tempfile
import time
from collections import Counter
from multiprocessing.connection import wait
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

KINDS = ("ok", "warning", "lvox_error", "exception", "hang", "memory", "crash")
_WORST = {k: i for i, k in enumerate(KINDS)}


def case_of(family: str, seed: int, index: int, max_ops: int = 6):
    import families
    import harness

    rng = random.Random(f"{seed}/{family}/{index}")
    return families.draw_case(family, harness.RandomSource(rng), max_ops=max_ops)


# ------------------------------------------------------------------------------------------ child


def _child(family: str, indices: list[int], seed: int, seconds: float | None, address_limit: int, conn) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = address_limit if hard == resource.RLIM_INFINITY else min(address_limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import warnings

    # As the test suite's config: lvox's own UserWarnings that are not LvoxWarnings are errors; the
    # harness records the rest (and LvoxWarnings) instead of printing them.
    warnings.simplefilter("always")
    warnings.filterwarnings("error", category=UserWarning, module=r"lvox(\.|$)")
    import families
    import harness

    families.warm(family)
    for i in indices:
        case = case_of(family, seed, i)
        try:
            with tempfile.TemporaryDirectory() as d:
                families.write_case(case, Path(d))  # the mutation is not part of the case's time
                conn.send(("start", i))
                results = [(label, harness.run_case(call, seconds=seconds or families.FAMILIES[family][2]))
                           for label, call in families.calls(case, Path(d))]
        except Exception as e:  # noqa: BLE001 -- the harness or a mutator failed, not lvox: say so
            import traceback

            conn.send(("done", i, [("(harness)", {"kind": "crash", "exc_type": "HarnessError",
                                                  "detail": f"harness error {type(e).__name__}: {e}",
                                                  "traceback": traceback.format_exc()})]))
            continue
        conn.send(("done", i, [(label, out.__dict__) for label, out in results]))
    conn.send(("end",))
    conn.close()


# ----------------------------------------------------------------------------------------- parent


def _blank(text: str) -> str:
    """A warning's message with paths and numbers blanked, to count alike warnings together."""
    import re

    text = re.sub(r"/[^\s:'\"]+", "<path>", text)
    return re.sub(r"\d+", "N", text)


class Tally:
    def __init__(self, family: str, out_dir: Path, seed: int):
        self.family, self.out_dir, self.seed = family, out_dir, seed
        self.cases = 0
        self.calls = Counter()       # kind -> calls
        self.case_kinds = Counter()  # worst kind -> cases
        self.signatures: dict[str, dict] = {}
        self.other_warnings = Counter()
        self.seconds = 0.0

    def record(self, index: int, results: list[tuple[str, dict]]):
        import harness

        self.cases += 1
        worst = "ok"
        for label, d in results:
            out = harness.Outcome(**d)
            self.calls[out.kind] += 1
            self.seconds += out.seconds
            for w in out.other_warnings:
                self.other_warnings[_blank(w)[:120]] += 1
            if _WORST[out.kind] > _WORST[worst]:
                worst = out.kind
            if out.failed:
                key = f"{label} | {out.signature()}"
                entry = self.signatures.setdefault(key, {"count": 0, "first": index, "kind": out.kind,
                                                         "call": label, "detail": out.detail[:600], "cases": []})
                entry["count"] += 1
                if len(entry["cases"]) < 50:
                    entry["cases"].append(index)
                if entry["count"] == 1:
                    self._save(index, label, out, len(self.signatures))
        self.case_kinds[worst] += 1

    def _save(self, index: int, label: str, out, n: int):
        import families

        case = case_of(self.family, self.seed, index)
        folder = self.out_dir / self.family / f"{n:03d}-{out.kind}-{index}"
        if folder.exists():
            shutil.rmtree(folder)
        (folder / "files").mkdir(parents=True)
        data = families.write_case(case, folder / "files")
        (folder / "case.txt").write_text(
            f"{case.describe(data, label)}\n\nreplay: python {Path(__file__).name} --seed {self.seed} "
            f"--replay {self.family}:{index}\n\noutcome: {out.kind}: {out.detail}\n\n{out.traceback}\n")
        (folder / "repro.py").write_text(families.reproducer(case, data, label))


def run_family(family: str, *, cases: int, seed: int, seconds: float, batch: int, jobs: int, address_limit: int,
               minutes: float | None, out_dir: Path, progress: bool = True) -> Tally:
    import families

    tally = Tally(family, out_dir, seed)
    if not families.seeds_of(family):
        print(f"{family}: no seeds (shared data missing?), skipped", flush=True)
        return tally
    calls_per_case = max(len(s.calls) for s in families.seeds_of(family))
    wall = (seconds or families.FAMILIES[family][2]) * calls_per_case + 20.0  # per case, in the parent
    ctx = mp.get_context("fork")
    pending = [list(range(i, min(i + batch, cases))) for i in range(0, cases, batch)]
    running: dict = {}  # conn -> [process, remaining indices, current index, started]
    start = time.monotonic()
    budget = None if minutes is None else minutes * 60.0
    last_print = start

    def launch(indices):
        parent, child = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_child, args=(family, indices, seed, seconds, address_limit, child), daemon=True)
        p.start()
        child.close()
        running[parent] = [p, list(indices), None, time.monotonic()]

    while pending or running:
        out_of_time = budget is not None and time.monotonic() - start > budget
        while pending and len(running) < jobs and not out_of_time:
            launch(pending.pop(0))
        if out_of_time:
            pending.clear()
        if not running:
            break
        for conn in wait(list(running), timeout=0.5):
            p, remaining, current, started = running[conn]
            try:
                msg = conn.recv()
            except EOFError:
                p.join(5)
                del running[conn]
                if current is not None:  # died inside a case
                    code = p.exitcode
                    import signal as _signal

                    what = (f"the child died of signal {-code} ({_signal.Signals(-code).name})" if code and code < 0
                            else f"the child exited with status {code}")
                    if code == 1 or code is None or code > 0:
                        what += " (a MemoryError outside the harness, or RLIMIT_AS hit by C code, ends it this way)"
                    tally.record(current, [("(child)", {"kind": "crash", "detail": what,
                                                        "exc_type": f"exit {code}"})])
                    rest = remaining[remaining.index(current) + 1:]
                    if rest and not out_of_time:
                        launch(rest)
                continue
            if msg[0] == "start":
                running[conn][2], running[conn][3] = msg[1], time.monotonic()
            elif msg[0] == "done":
                tally.record(msg[1], msg[2])
                running[conn][2] = None
            elif msg[0] == "end":
                p.join(5)
                del running[conn]
        now = time.monotonic()
        for conn, (p, remaining, current, started) in list(running.items()):
            if current is not None and now - started > wall:
                p.kill()
                p.join(5)
                del running[conn]
                tally.record(current, [("(child)", {"kind": "hang", "exc_type": "WallTimeout",
                                                    "detail": f"no result after {wall:.0f} s of wall time; killed "
                                                              "(stuck outside Python?)"})])
                rest = remaining[remaining.index(current) + 1:]
                if rest and not (budget is not None and now - start > budget):
                    launch(rest)
        if progress and now - last_print > 15:
            last_print = now
            print(f"  {family}: {tally.cases} cases, {dict(tally.case_kinds)} ({now - start:.0f} s)", flush=True)
    tally.wall = time.monotonic() - start
    return tally


def report(tallies: list[Tally]) -> dict:
    rows = []
    head = f"{'family':18s} {'cases':>6s} {'calls':>6s} " + " ".join(f"{k:>10s}" for k in KINDS) + "   wall"
    print("\nper call outcomes\n" + head)
    for t in tallies:
        print(f"{t.family:18s} {t.cases:6d} {sum(t.calls.values()):6d} " +
              " ".join(f"{t.calls[k]:10d}" for k in KINDS) + f" {getattr(t, 'wall', 0):6.0f}s")
        rows.append({"family": t.family, "cases": t.cases, "calls": dict(t.calls), "cases_by_worst": dict(t.case_kinds),
                     "wall_s": round(getattr(t, "wall", 0), 1), "other_warnings": dict(t.other_warnings),
                     "failures": t.signatures})
    print("\nper case (worst outcome of its calls)\n" + f"{'family':18s} {'cases':>6s} " +
          " ".join(f"{k:>10s}" for k in KINDS))
    for t in tallies:
        print(f"{t.family:18s} {t.cases:6d} " + " ".join(f"{t.case_kinds[k]:10d}" for k in KINDS))
    print("\ndistinct failures")
    for t in tallies:
        for key, e in sorted(t.signatures.items(), key=lambda kv: -kv[1]["count"]):
            print(f"- {t.family}: {e['kind']} x{e['count']} (first: case {e['first']}, call {e['call']}): "
                  f"{e['detail'][:300]}")
        if t.other_warnings:
            top = ", ".join(f"{w!r} x{n}" for w, n in t.other_warnings.most_common(6))
            print(f"  {t.family}: {sum(t.other_warnings.values())} non-lvox warnings, most common: {top}")
    return {"families": rows}


def replay(spec: str, seed: int, seconds: float | None) -> int:
    import families

    family, index = spec.rsplit(":", 1)
    case = case_of(family, seed, int(index))
    with tempfile.TemporaryDirectory() as d:
        for label, out, data in families.run(case, Path(d), seconds=seconds, check=False):
            print(case.describe(data, label))
            print(f"-> {out.kind}: {out.detail}\n{out.traceback}")
            if out.failed:
                print("reproducer:\n" + families.reproducer(case, data, label))
    return 0


def main(argv=None) -> int:
    import families

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", action="append", help=f"one of {', '.join(families.FAMILIES)} or 'all' (repeatable)")
    ap.add_argument("--cases", type=int, default=2000, help="cases per family (default 2000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=None,
                    help="per-call deadline inside the child (default: the family's, 5 or 10 s)")
    ap.add_argument("--minutes", type=float, default=None, help="stop starting batches after this many minutes per "
                                                                 "family")
    ap.add_argument("--batch", type=int, default=100, help="cases per child process (default 100)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="children at once (default: CPU count)")
    ap.add_argument("--address-gib", type=float, default=4.0, help="RLIMIT_AS of each child in GiB (default 4)")
    ap.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "lvox-fuzz-campaign",
                    help="reproducers and summary.json go here")
    ap.add_argument("--replay", metavar="FAMILY:INDEX", help="run one case here and print its outcome")
    args = ap.parse_args(argv)
    if args.replay:
        return replay(args.replay, args.seed, args.seconds)
    names = args.family or ["all"]
    if "all" in names:
        names = list(families.FAMILIES)
    unknown = [n for n in names if n not in families.FAMILIES]
    if unknown:
        ap.error(f"unknown family {', '.join(unknown)}; families: {', '.join(families.FAMILIES)}")
    args.out.mkdir(parents=True, exist_ok=True)
    tallies = []
    for name in names:
        print(f"{name}: up to {args.cases} cases, seed {args.seed}", flush=True)
        tallies.append(run_family(name, cases=args.cases, seed=args.seed, seconds=args.seconds, batch=args.batch,
                                  jobs=args.jobs, address_limit=int(args.address_gib * 2**30), minutes=args.minutes,
                                  out_dir=args.out))
    summary = report(tallies)
    summary.update({"seed": args.seed, "seconds": args.seconds, "address_gib": args.address_gib})
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    print(f"\nreproducers and summary.json in {args.out}")
    return 1 if any(t.signatures for t in tallies) else 0


if __name__ == "__main__":
    sys.exit(main())
