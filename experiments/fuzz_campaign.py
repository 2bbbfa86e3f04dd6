"""Long end-to-end fuzz campaign: does any scene break the pipeline?

Question: over ≥ 100,000 random scenes, perturbed data scenes and corrupted documents, does
any case raise anything but the expected ``SceneError``, break a clipper invariant (0 ≤ lit
area ≤ area, finite vertices, the ray-cast oracle), give a non-finite reference image, or (on
a sample) a JAX image that differs from the reference by more than 1e-9 or a non-finite
gradient with respect to the light?

Command (one core per shard, in the background; about 100 CPU minutes for 100,000 cases)::

    .venv/bin/python experiments/fuzz_campaign.py --cases 100000

Each case ``i`` is drawn from its own generator ``numpy.random.default_rng([seed, i])``, so a
case is reproducible alone (``--only I`` reruns it and prints the traceback) and the campaign
is resumable: the table is rewritten every ``--chunk`` cases and ``--resume`` continues after
the last finished chunk. The case mix is 40 % random scenes (boxes / tilted quads and convex
polygons / concave polygons with holes, point and directional lights, random cameras), 35 %
valid perturbations of the light data scenes (rigid object motions, moved lights, moved
camera), 25 % corruptions (of any data scene, site and bump-sphere included, or of a random
one) which must raise exactly ``SceneError``. The ray-cast oracle runs on every
``--oracle-every``-th valid case, JAX on every ``--jax-every``-th, limited to
``--jax-buckets`` size buckets per chunk of ``--chunk`` cases (a case in another bucket is
counted as skipped; compiled functions are shared by the chunks a process runs, and each
chunk's budget is its own, so what a chunk checks does not depend on what ran before it).

``--scheduler ADDRESS`` sends the chunks to a running ``dask.distributed`` scheduler
(``jaxshade.sun.DaskCluster``, the engine of ``sun-study``) instead of running them here one
after another; the table is the same either way (chunks are checked, then counted in case
order; ``cpu_seconds`` then counts this process only).
The generators, the case runner and the checks are :mod:`jaxshade.testing.fuzz` (those of
``tests/test_pipeline_fuzz.py``).

Output: ``experiments/out/fuzz_campaign.json`` (counts, failures by kind, each failure's case
index, description and message) and a printed summary.

Last result (2026-12-14, 100,000 cases as two shards ``--first 0 --cases 50000`` and
``--first 50000 --cases 100000``, seed 20240608, jax 0.10.2 / numpy 2.4 / shapely 2.2, shared
2-core machine): 1 failure (case 26545, an occluder piercing the floor: fixed, see
``experiments/README.md``); 74,913 valid cases passed (oracle on 7,514, JAX on 1,432), 25,086
expected SceneErrors; 61 ms of CPU per case (100,000 cases ≈ 100 CPU minutes), each new JAX
bucket 10–20 s of compiling. ``--family piercing`` runs only the piercing generator.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

FAMILIES = (("random", 0.40), ("perturbed", 0.35), ("corrupted", 0.25))


def family_of(rng: np.random.Generator) -> str:
    u = rng.random()
    acc = 0.0
    for name, p in FAMILIES:
        acc += p
        if u < acc:
            return name
    return FAMILIES[-1][0]


def one(i: int, seed: int, args, jax_checker, fuzz):
    """Run case i; returns (family, description, result or CaseFailure)."""
    rng = np.random.default_rng([seed, i])
    family = args.family or family_of(rng)
    doc, corrupted, base, what = fuzz.make_case(fuzz.RngDraw(rng), family)
    use_jax = jax_checker is not None and not corrupted and i % args.jax_every == 0
    oracle = args.oracle_points if (not corrupted and i % args.oracle_every == 0) else 0
    try:
        res = fuzz.run_case(doc, corrupted=corrupted, base_dir=base, oracle_points=oracle,
                            jax_checker=jax_checker if use_jax else None)
    except fuzz.CaseFailure as e:
        return family, what, e, oracle > 0
    return family, what, res, oracle > 0


@dataclass(frozen=True)
class Campaign:
    """The settings every chunk needs (sent once to every worker)."""

    seed: int
    family: str | None
    jax_every: int
    jax_buckets: int
    oracle_every: int
    oracle_points: int


_COMPILED: dict = {}  # per process: the JAX stage's compiled functions, shared by all chunks


def run_chunk(campaign: Campaign, first: int, stop: int) -> dict:
    """The unit of the campaign: cases ``first`` .. ``stop - 1``, one record each, and the
    JAX buckets this chunk admitted. Each case draws from ``default_rng([seed, i])`` and each
    chunk gets its own bucket budget (``jax_buckets``), so a chunk's records do not depend on
    where or after what it ran (compiled functions are shared within a process)."""
    import jax

    jax.config.update("jax_enable_x64", True)  # a fresh worker process has not set it
    from jaxshade.testing import fuzz

    checker = (fuzz.JaxChecker(campaign.jax_buckets, store=_COMPILED)
               if campaign.jax_buckets > 0 else None)
    records = []
    for i in range(first, stop):
        family, what, res, oracle = one(i, campaign.seed, campaign, checker, fuzz)
        rec = {"case": i, "family": family, "what": what, "oracle": bool(oracle)}
        if isinstance(res, fuzz.CaseFailure):
            rec.update(failure=res.kind, message=str(res)[:500])
        else:
            rec.update(outcome=res.outcome, jax=res.jax, fragments=int(res.fragments))
        records.append(rec)
    return {"first": first, "stop": stop, "records": records,
            "jax_buckets": checker.compiled if checker is not None else 0}


def check_chunk(got, first: int, stop: int) -> dict:
    """A chunk's result as it must be before it is counted: one record per case, in order,
    each a failure or an outcome. ``ValueError`` if not."""
    recs = got.get("records") if isinstance(got, dict) else None
    ok = (isinstance(recs, list) and got.get("first") == first and got.get("stop") == stop
          and [r.get("case") for r in recs] == list(range(first, stop))
          and all(("failure" in r) != ("outcome" in r) for r in recs))
    if not ok:
        raise ValueError(f"fuzz_campaign: a malformed result for cases {first}..{stop - 1}")
    return got


def fold(state: dict, got: dict) -> None:
    """Add one chunk's records to the campaign's table ``state``."""
    for rec in got["records"]:
        state["cases_run"] += 1
        fam = state["by_family"].setdefault(rec["family"], {"cases": 0, "failures": 0})
        fam["cases"] += 1
        if "failure" in rec:
            fam["failures"] += 1
            kind = rec["failure"]
            state["failures_by_kind"][kind] = state["failures_by_kind"].get(kind, 0) + 1
            if len(state["failures"]) < 500:
                state["failures"].append({"case": rec["case"], "kind": kind, "what": rec["what"],
                                          "message": rec["message"]})
            print(f"case {rec['case']}: FAIL {rec['what']}: {rec['message']}"[:400],
                  file=sys.stderr)
            continue
        state["oracle_cases"] += int(rec["oracle"])
        if rec["outcome"] == "scene_error":
            state["scene_errors"] += 1
        else:
            state["valid_ok"] += 1
            state["fragments"] += rec["fragments"]
        if rec["jax"] == "ok":
            state["jax_ok"] += 1
        elif rec["jax"] == "skipped_bucket":
            state["jax_skipped_bucket"] += 1
    state["jax_buckets"] = max(state["jax_buckets"], got["jax_buckets"])


def chunks_of(first: int, stop: int, chunk: int) -> list[tuple[int, int]]:
    """Half-open ranges of case indices, cut at multiples of ``chunk``."""
    out, a = [], first
    while a < stop:
        b = min((a // chunk + 1) * chunk, stop)
        out.append((a, b))
        a = b
    return out


def run_chunks(campaign: Campaign, chunks, scheduler, on_chunk) -> None:
    """Every chunk, in this process or (``scheduler``: an address) on a running
    ``dask.distributed`` scheduler; ``on_chunk(result)`` in case order, each checked first."""
    from jaxshade.sun import DaskCluster, InProcess

    engine = DaskCluster(address=scheduler, label="fuzz-campaign") if scheduler else InProcess()
    tasks = [(k, c) for k, c in enumerate(chunks)]
    waiting, nxt = {}, 0
    for k, got in engine.map(run_chunk, campaign, tasks):
        waiting[k] = check_chunk(got, *chunks[k])
        while nxt in waiting:  # chunks finish in any order; they are counted in order
            on_chunk(waiting.pop(nxt))
            nxt += 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=20240608)
    ap.add_argument("--out", default=str(HERE / "out" / "fuzz_campaign.json"))
    ap.add_argument("--chunk", type=int, default=1000, help="cases between table rewrites")
    ap.add_argument("--first", type=int, default=0,
                    help="first case index: a shard runs cases FIRST .. CASES-1 (run shards "
                         "in parallel processes, each with its own --out)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the chunks of --chunk cases on this running dask.distributed "
                         "scheduler (tcp://host:port); default: in this process")
    ap.add_argument("--jax-every", type=int, default=50)
    ap.add_argument("--jax-buckets", type=int, default=60, help="distinct JAX compilations")
    ap.add_argument("--oracle-every", type=int, default=10)
    ap.add_argument("--oracle-points", type=int, default=12)
    ap.add_argument("--only", type=int, default=None, help="rerun one case, show traceback")
    ap.add_argument("--family", choices=("random", "piercing", "grazing", "perturbed",
                                         "corrupted"),
                    default=None, help="run every case from this family (default: the mix "
                    "40 %% random, 35 %% perturbed, 25 %% corrupted); 'piercing': polygons "
                    "cutting through the floor and one another, 'grazing': boxes on a dyadic grid "
                    "under a sun grazing their walls; both outside the mix")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxshade.testing import fuzz

    jax_checker = fuzz.JaxChecker(args.jax_buckets) if args.jax_buckets > 0 else None
    if args.only is not None:
        rng = np.random.default_rng([args.seed, args.only])
        family = args.family or family_of(rng)
        doc, corrupted, base, what = fuzz.make_case(fuzz.RngDraw(rng), family)
        print(f"case {args.only}: {what}")
        try:
            res = fuzz.run_case(doc, corrupted=corrupted, base_dir=base,
                                oracle_points=args.oracle_points, jax_checker=jax_checker)
            print(res)
        except fuzz.CaseFailure:
            traceback.print_exc()
            print(json.dumps(doc))
            return 1
        return 0

    out = Path(args.out)
    state = {"seed": args.seed, "cases_run": 0, "scene_errors": 0, "valid_ok": 0,
             "oracle_cases": 0, "jax_ok": 0, "jax_skipped_bucket": 0, "jax_buckets": 0,
             "by_family": {}, "failures_by_kind": {}, "failures": [], "seconds": 0.0,
             "fragments": 0, "family": args.family or "mix"}
    start = 0
    if args.resume and out.exists():
        state = json.loads(out.read_text())
        if state["seed"] != args.seed:
            print(f"--resume: {out} was run with seed {state['seed']}", file=sys.stderr)
            return 2
        if state.get("family", "mix") != (args.family or "mix"):
            print(f"--resume: {out} was run with --family {state.get('family', 'mix')}",
                  file=sys.stderr)
            return 2
        start = state["cases_run"]
        state["jax_buckets"] = 0  # compilations are per process
    t0 = time.perf_counter() - state["seconds"]
    cpu0 = state.get("cpu_seconds", 0.0) - time.process_time()  # CPU time: the rate on one core

    def save():
        state["seconds"] = round(time.perf_counter() - t0, 2)
        state["cpu_seconds"] = round(cpu0 + time.process_time(), 2)
        state["failures_total"] = len(state["failures"])
        state["seconds_per_case"] = round(state["seconds"] / max(state["cases_run"], 1), 5)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp")
        tmp.write_text(json.dumps(state, indent=1) + "\n")
        tmp.replace(out)

    state["first_case"] = args.first
    campaign = Campaign(args.seed, args.family, args.jax_every, args.jax_buckets,
                        args.oracle_every, args.oracle_points)

    def on_chunk(got):
        fold(state, got)
        save()
        print(f"{got['stop']} cases, {len(state['failures'])} failures, "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)

    run_chunks(campaign, chunks_of(args.first + start, args.cases, args.chunk), args.scheduler,
               on_chunk)
    save()
    s = state
    fams = ", ".join(f"{k} {v['cases']}" for k, v in sorted(s["by_family"].items()))
    print(f"cases run: {s['cases_run']} ({fams})")
    print(f"valid cases passed: {s['valid_ok']} (ray-cast oracle on {s['oracle_cases']})")
    print(f"SceneErrors (expected, from corruption): {s['scene_errors']}")
    print(f"JAX checked: {s['jax_ok']} (skipped, bucket not compiled: {s['jax_skipped_bucket']};"
          f" most buckets admitted by one chunk: {s['jax_buckets']})")
    print(f"failures: {s['failures_total']} {json.dumps(s['failures_by_kind'])}")
    print(f"seconds: {s['seconds']:.1f} wall ({1000 * s['seconds_per_case']:.1f} ms per case), "
          f"{s['cpu_seconds']:.1f} CPU ({1000 * s['cpu_seconds'] / max(s['cases_run'], 1):.1f} ms "
          "per case)")
    print(f"table: {out}")
    return 1 if s["failures_total"] else 0


if __name__ == "__main__":
    sys.exit(main())
