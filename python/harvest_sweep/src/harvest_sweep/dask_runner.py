"""harvest-sweep-dask PLAN_DIR [--scheduler ADDRESS]: a sweep plan on Dask.

The plan (PLAN_DIR/plan.json) is what `harness sweep SCENARIO ... --plan-only`
wrote. Each variant that has not finished (no whole variants/NNNN/summary.json)
becomes one task. A task runs the harness binary in a child process of the
worker (`harness sweep DIR --variant N --fmus FMUS`), in a folder of the
worker's own, with the plan's timeout; it returns the variant's record
(summary.json, or error.json, and log.txt) and this process writes it into
PLAN_DIR/variants/NNNN/, the layout the local runner writes. Then
`harness sweep PLAN_DIR --collect`, the same collector as the local sweep,
builds the table: the same plan gives the same table, byte for byte.

The FMUs, the scenario, the plan and the harness binary travel to the
workers once (client.scatter(..., broadcast=True)); each worker machine
writes them into a cache folder of this run, $TMPDIR/harvest-sweep-<digest
of the files>-<run token> (the worker processes of a machine share it), and
the run removes it from every worker when its tasks are done, failed or
interrupted (client.run; a worker that died keeps its copy until the
machine's temporary files are cleaned). Workers are processes (fmpy and
the FMUs' own loaders change the working directory: threads would race);
the LocalCluster has one thread per worker process.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SUMMARY = "summary.json"
ERROR = "error.json"
LOG = "log.txt"


def seconds_text(s: float) -> str:
    """Seconds as the harness writes them in a timeout's error."""
    if float(s).is_integer() and abs(s) < 1e15:
        return str(int(s))
    return repr(float(s))


def complete(vdir: Path) -> bool:
    """A whole summary.json: the record that a variant finished."""
    try:
        v = json.loads((vdir / SUMMARY).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(v, dict) and isinstance(v.get("figures"), list)


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def error_json(status: str, error: str) -> bytes:
    """error.json as the harness writes it (serde_json, pretty)."""
    return (json.dumps({"status": status, "error": error}, indent=2, ensure_ascii=False) + "\n").encode()


def _cache(payload: dict) -> Path:
    """This run's cache folder on this machine."""
    return Path(tempfile.gettempdir()) / f"harvest-sweep-{payload['digest'][:16]}-{payload['run']}"


def _remove_cache(payload: dict) -> None:
    """Runs on each worker at the end of the run (client.run)."""
    shutil.rmtree(_cache(payload), ignore_errors=True)


def _materialise(payload: dict) -> Path:
    """The payload's files in this machine's cache (once per run)."""
    root = _cache(payload)
    done = root / ".complete"
    if done.exists():
        return root
    stage = Path(tempfile.mkdtemp(prefix="harvest-sweep-stage-"))
    (stage / "fmus").mkdir()
    for key, data in payload["fmus"].items():
        (stage / "fmus" / key).write_bytes(data)
    (stage / "scenario.toml").write_text(payload["scenario_text"])
    harness = stage / "harness"
    harness.write_bytes(payload["harness"])
    harness.chmod(0o755)
    (stage / ".complete").write_text("")
    try:
        os.rename(stage, root)
    except OSError:
        # Another worker process on this machine was first.
        shutil.rmtree(stage, ignore_errors=True)
    return root


def run_variant(index: int, payload: dict) -> dict:
    """One variant in a child process of this worker; never raises."""
    try:
        cache = _materialise(payload)
        work = Path(tempfile.mkdtemp(prefix=f"harvest-sweep-v{index:04d}-"))
        try:
            (work / "plan.json").write_text(payload["plan_text"])
            plan = json.loads(payload["plan_text"])
            vdir = work / plan["variants"][index]["dir"]
            vdir.mkdir(parents=True)
            cmd = [str(cache / "harness"), "sweep", str(work), "--variant", str(index), "--fmus", str(cache / "fmus")]
            if not Path(plan["scenario"]).is_file():
                cmd += ["--scenario-file", str(cache / "scenario.toml")]
            timeout = float(plan["timeout"])
            out = {"index": index}
            with open(vdir / LOG, "wb") as log:
                try:
                    proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, timeout=timeout)
                    code = proc.returncode
                except subprocess.TimeoutExpired:
                    code = None
            if code is None:
                out[ERROR] = error_json("timeout", f"timed out after {seconds_text(timeout)} s")
            elif code == 0 and complete(vdir):
                out[SUMMARY] = (vdir / SUMMARY).read_bytes()
            elif (vdir / ERROR).exists():
                out[ERROR] = (vdir / ERROR).read_bytes()
            elif code < 0:
                out[ERROR] = error_json("failed", f"killed by signal {-code}")
            elif code == 0:
                out[ERROR] = error_json("failed", "exited without writing summary.json")
            else:
                out[ERROR] = error_json("failed", f"exit status {code}")
            out[LOG] = (vdir / LOG).read_bytes()
            return out
        finally:
            shutil.rmtree(work, ignore_errors=True)
    except Exception as e:  # noqa: BLE001 - a task reports, it does not raise
        return {"index": index, ERROR: error_json("failed", f"worker: {type(e).__name__}: {e}")}


def default_harness() -> str:
    found = shutil.which("harness")
    if found:
        return found
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "target" / "release" / "harness"
        if candidate.is_file():
            return str(candidate)
    return "harness"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="harvest-sweep-dask",
        description="Run the variants of a harness sweep plan on Dask, then collect the table with the harness.",
    )
    ap.add_argument("plan_dir", type=Path, help="the folder of plan.json (harness sweep SCENARIO ... --plan-only --out DIR)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786); default: a LocalCluster")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: the number of cores)")
    ap.add_argument("--harness", default=None, help="the harness binary (default: harness on PATH, else target/release/harness)")
    ap.add_argument("--no-collect", action="store_true", help="run the variants only")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)

    plan_path = a.plan_dir / "plan.json"
    try:
        plan_text = plan_path.read_text()
        plan = json.loads(plan_text)
    except (OSError, ValueError) as e:
        print(f"harvest-sweep-dask: {plan_path}: {e}", file=sys.stderr)
        return 2
    if plan.get("version") != 1:
        print(f"harvest-sweep-dask: {plan_path}: plan version {plan.get('version')} (this reads 1)", file=sys.stderr)
        return 2
    harness = a.harness or default_harness()
    if not Path(harness).is_file():
        print(f"harvest-sweep-dask: no harness binary at {harness} (build it: cargo build --release -p harness)", file=sys.stderr)
        return 2
    if a.workers is not None and a.workers < 1:
        print("harvest-sweep-dask: --workers must be at least 1", file=sys.stderr)
        return 2

    variants = plan["variants"]
    todo = [v["index"] for v in variants if not complete(a.plan_dir / v["dir"])]
    if not a.quiet:
        print(f"harvest-sweep-dask: {len(variants) - len(todo)} of {len(variants)} variants already finished; running {len(todo)}", file=sys.stderr)
    for k in todo:
        vdir = a.plan_dir / variants[k]["dir"]
        shutil.rmtree(vdir, ignore_errors=True)
        vdir.mkdir(parents=True)

    failed = 0
    if todo:
        from dask.distributed import Client, LocalCluster, as_completed

        payload = {
            "fmus": {f["key"]: Path(f["path"]).read_bytes() for f in plan["fmus"]},
            "scenario_text": Path(plan["scenario"]).read_text(),
            "plan_text": plan_text,
            "harness": Path(harness).read_bytes(),
        }
        h = hashlib.sha256()
        for key in sorted(payload["fmus"]):
            h.update(key.encode() + b"\0" + payload["fmus"][key])
        h.update(payload["scenario_text"].encode() + payload["harness"])
        payload["digest"] = h.hexdigest()
        # Two runs of the same files at once keep apart: each removes its own.
        payload["run"] = secrets.token_hex(4)
        cluster = None
        started = time.monotonic()
        if a.scheduler:
            client = Client(a.scheduler)
        else:
            n = a.workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        if not a.quiet:
            print(f"harvest-sweep-dask: cluster ready in {time.monotonic() - started:.3f} s", file=sys.stderr)
        t_tasks = time.monotonic()
        try:
            [shipped] = client.scatter([payload], broadcast=True)
            futures = client.map(run_variant, todo, payload=shipped, pure=False)
            for n_done, fut in enumerate(as_completed(futures), 1):
                rec = fut.result()
                vdir = a.plan_dir / variants[rec["index"]]["dir"]
                if LOG in rec:
                    write_atomic(vdir / LOG, rec[LOG])
                if SUMMARY in rec:
                    write_atomic(vdir / SUMMARY, rec[SUMMARY])
                    status = "ok"
                else:
                    write_atomic(vdir / ERROR, rec[ERROR])
                    failed += 1
                    status = json.loads(rec[ERROR])["status"]
                if not a.quiet:
                    print(f"harvest-sweep-dask: [{n_done}/{len(todo)}] variant {rec['index']:04d} {status}", file=sys.stderr)
            if not a.quiet:
                print(f"harvest-sweep-dask: tasks done in {time.monotonic() - t_tasks:.3f} s", file=sys.stderr)
        finally:
            try:
                client.run(_remove_cache, {"digest": payload["digest"], "run": payload["run"]})
            except Exception as e:  # noqa: BLE001 - the run's own outcome matters more
                folder = f"harvest-sweep-{payload['digest'][:16]}-{payload['run']}"
                print(f"harvest-sweep-dask: could not remove the workers' cache {folder}: {e}", file=sys.stderr)
            finally:
                client.close()
            if cluster is not None:
                cluster.close()
    if not a.quiet:
        print(f"harvest-sweep-dask: ran {len(todo)} variants ({failed} failed)", file=sys.stderr)
    if a.no_collect:
        return 0
    return subprocess.run([harness, "sweep", str(a.plan_dir), "--collect"]).returncode


if __name__ == "__main__":
    sys.exit(main())
