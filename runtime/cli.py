"""The runtime's own commands: ``ps``, ``call`` and ``component`` (shared_attention/cli.py has them all).

    shared-attention ps [--json FILE] [--run DIR]
    shared-attention call COMPONENT SERVICE [ARGS...] [--run DIR] [--timeout S] [--no-wait]
    shared-attention component NAME [options]      (one component in the foreground)

Which system they talk to: ``--router`` (or ``--zenoh-config``, or ``$SA_ROUTER``) names one
router; else every live launch of this user (runtime/live_launches.py), or the one ``--run DIR``
picks. Nothing there: one line and exit code 1 within about 2 s, never a hang.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from shared_attention.interfaces import knobs
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument

#: each command's one-line summary (its parser's description; shared_attention/cli.py lists them)
SUMMARIES = {
    "ps": "List the live components: status, messages in and out, services.",
    "call": "Call a service of a live component; an activity is waited for.",
    "component": "Run one component in the foreground.",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    handlers = {"ps": _ps, "call": _call, "component": _component}
    if not argv or argv[0] not in handlers:
        print(f"error: the runtime's commands are {', '.join(handlers)}", file=sys.stderr)
        return 2
    return handlers[argv[0]](argv[1:])


def _component(argv: list[str]) -> int:
    from shared_attention.runtime.run import main as run_main

    return run_main(argv)


#: how long ``ps`` and ``call`` wait for a router before they say there is none
CONNECT_TIMEOUT_S = 1.5


def _router_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--router", default=None, help="Zenoh router endpoint (default: $SA_ROUTER, else every live launch of yours)"
    )
    p.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 configuration file")
    p.add_argument("--run", default=None, metavar="DIR", help="the live launch running in this run directory")


def _targets(args: argparse.Namespace) -> tuple[list[dict], str | None]:
    """The systems to talk to, as [{"router", "run_dir"}], or an error line."""
    from shared_attention.runtime.live_launches import pick

    env_router = knobs.value("SA_ROUTER")
    if args.router or args.zenoh_config or (env_router and not args.run):
        return [{"router": args.router or env_router, "run_dir": None}], None
    return pick(args.run)


def _open(target: dict, config_file: str | None):
    """A Client of ``target``, or an error line."""
    from shared_attention.runtime.client import Client
    from shared_attention.runtime.zenoh_session import RouterUnreachable, ZenohConfigError

    try:
        return Client(target["router"], config_file, connect_timeout_s=CONNECT_TIMEOUT_S), None
    except (RouterUnreachable, ZenohConfigError) as e:
        return None, str(e)


def _ps(argv: list[str]) -> int:
    p = CommandParser(prog="shared-attention ps", description=SUMMARIES["ps"])
    _router_arg(p)
    add_json_argument(p, "one object per component (ports, tasks, services, clock)")
    args = p.parse_args(argv)
    with JsonOut(args.json) as out:
        return _ps_run(args, out)


def _ps_run(args: argparse.Namespace, out: JsonOut) -> int:
    targets, error = _targets(args)
    if error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    rows, errors = [], []
    for target in targets:
        client, error = _open(target, args.zenoh_config)
        if error:
            errors.append(error)
            continue
        with client:
            rows += [{**r, "run_dir": target["run_dir"], "router": target["router"]} for r in _ps_rows(client)]
    rows = _dedupe(rows)
    out.write(rows)
    for e in errors:
        print(f"error: {e}", file=sys.stderr)
    if args.json:
        return 0 if rows or not errors else 1
    if not rows:
        if not errors:
            print("no live components", file=sys.stderr)
        return 1
    runs = sorted({r["run_dir"] for r in rows if r["run_dir"]})
    several_hosts = any(r["host"] for r in rows)
    if several_hosts:
        rows.sort(key=lambda r: (r["host"], r["component"]))
    for run in runs or [None]:
        if run is not None and len(targets) > 1 and not several_hosts:
            print(f"launch in {run}:")
        host_col = f"{'host':<14}" if several_hosts else ""
        clock_col = f"{'clock offset ms':>17}{'+-':>8}  " if several_hosts else ""
        print(
            f"{'component':<14}{host_col}{'pid':>8}  {'status':<9}{'in msgs':>9}{'rejected':>9}{'out msgs':>9}  "
            f"{clock_col}services"
        )
        for r in rows:
            if run is not None and r["run_dir"] != run and not several_hosts:
                continue
            ins = [x for x in r["ports"] if x["direction"] == "in"]
            outs = [x for x in r["ports"] if x["direction"] == "out"]
            clock = f"{_clock_cell(r):>25}  " if several_hosts else ""
            host = f"{r['host'] or '-':<14}" if several_hosts else ""
            print(
                f"{r['component']:<14}{host}{r['pid'] or '-':>8}  {r['status']:<9}{sum(x['messages'] for x in ins):>9}"
                f"{sum(x['rejected'] for x in ins):>9}{sum(x['messages'] for x in outs):>9}  {clock}"
                f"{', '.join(r['services'])}"
            )
        if several_hosts:
            break  # every launch of a deployment sees every host's components: one table
    for r in rows:  # a component that paces the loop says whether it keeps its rate (runtime/degrade.py)
        if r.get("health"):
            print(f"health: {r['health']}")
    return 0


def _ps_rows(c) -> list[dict]:
    from shared_attention.interfaces.components import ALL_COMPONENTS

    rows = []
    for name in c.alive():
        st = c.state(name)
        decl = ALL_COMPONENTS.get(name)
        row = {
            "component": name,
            "pid": st.pid if st else None,
            "status": st.status if st else "unknown",
            "ports": [
                {
                    "name": x.name,
                    "direction": x.direction,
                    "key": x.key,
                    "messages": x.messages,
                    "rejected": x.rejected,
                    "dropped": x.dropped,
                }
                for x in (st.ports if st else [])
            ],
            "services": [s.name for s in decl.services] if decl else (st.services if st else []),
            "tasks": [
                {
                    "name": t.name,
                    "period_s": t.period_s,
                    "cycles": t.cycles,
                    "mean_period_s": t.mean_period_s,
                    "jitter_s": t.jitter_s,
                    "overruns": t.overruns,
                }
                for t in (st.tasks if st else [])
            ],
            "info": st.info if st else {},
        }
        info = row["info"]
        row["host"] = info.get("host", "")
        row["clock_offset_ms"] = info.get("clock_offset_ms")
        row["clock_uncertainty_ms"] = info.get("clock_uncertainty_ms")
        row["clock_ok"] = info.get("clock_ok")
        row["health"] = info.get("health")
        rows.append(row)
    return rows


def _dedupe(rows: list[dict]) -> list[dict]:
    """One row per (host, component, pid): the launches of one deployment see the same components."""
    seen, out = set(), []
    for r in rows:
        k = (r["host"], r["component"], r["pid"])
        if k not in seen:
            seen.add(k)
            out.append(r)
    return out


def _clock_cell(r: dict) -> str:
    """``-250.012 +- 0.031`` (the offset added to the component's clock to reach the router
    host's, and its uncertainty), ``! `` in front when over the bound (its outputs are flagged)."""
    off, unc = r.get("clock_offset_ms"), r.get("clock_uncertainty_ms")
    if off is None:
        return "-"
    flag = "" if r.get("clock_ok") == "true" else "! "
    return f"{flag}{off}{unc:>8}" if unc is not None else f"{flag}{off}"


def _call(argv: list[str]) -> int:
    """Call a service; exit 0 on a result, 1 with one line on stderr on an error reply. A service
    that starts an activity is waited for (``--timeout``) and exits 1 when it fails, is
    interrupted or is still running at the timeout, with the reason."""
    from shared_attention.runtime.client import ServiceCallError

    p = CommandParser(
        prog="shared-attention call",
        description=SUMMARIES["call"],
        epilog="ARGS: key=value pairs (values in JSON), a JSON object, or one "
        "bare value for an attribute (shared-attention call geo mu 0.6)",
    )
    _router_arg(p)
    p.add_argument("component", help="the component's name (shared-attention ps lists the live ones)")
    p.add_argument("service", help="the service's name (shared-attention ps lists each component's)")
    p.add_argument("args", nargs="*", help="the service's arguments (below)")
    p.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        help="seconds to wait for the reply and, for an activity, for its end (default 30)",
    )
    p.add_argument("--no-wait", action="store_true", help="an activity: print its id, do not wait for its end")
    a = p.parse_args(argv)
    try:
        call_args = parse_call_args(a.args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    end = time.monotonic() + a.timeout
    targets, error = _targets(a)
    if not error and len({t.get("deployment") for t in targets}) == 1 and targets[0].get("deployment"):
        targets = targets[:1]  # the hosts of one deployment: any one's router reaches every component
    if not error and len(targets) > 1:
        error = (
            f"{len(targets)} launches are running ({', '.join(t['run_dir'] for t in targets)}): pick one with --run DIR"
        )
    client = None
    if not error:
        client, error = _open(targets[0], a.zenoh_config)
    if error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    with client as c:
        try:
            result = c.call(a.component, a.service, call_args, a.timeout)
            if _started_activity(result) and not a.no_wait:
                result = _wait(c, a.component, result, end)
        except ServiceCallError as e:
            print(f"error: {e.kind}: {e.message}", file=sys.stderr)
            return 1
    print(result if isinstance(result, str) else json.dumps(result, indent=1))
    return 0


def _started_activity(result) -> bool:
    return isinstance(result, dict) and "activity_id" in result and "activity" in result


def _wait(c, component: str, started: dict, end: float) -> dict:
    """The activity's final status; ``ServiceCallError`` when it did not end done."""
    from shared_attention.runtime.client import ServiceCallError

    act_id, name = started["activity_id"], f"{component} {started['activity']} #{started['activity_id']}"
    try:
        st = c.wait_activity(component, act_id, max(0.0, end - time.monotonic()))
    except KeyboardInterrupt:
        c.call(component, "interrupt", {"activity_id": act_id})
        raise ServiceCallError("interrupted", f"{name} interrupted from the keyboard") from None
    if st["status"] == "running":
        progress = st.get("progress") or "no progress"
        raise ServiceCallError(
            "timeout",
            f"{name} still running at the --timeout ({progress}); stop it with: "
            f"shared-attention call {component} interrupt activity_id={act_id}",
        )
    if st["status"] == "failed":
        raise ServiceCallError("failed", f"{name} failed: {st.get('error') or 'no reason given'}")
    if st["status"] == "interrupted":
        raise ServiceCallError("interrupted", f"{name} was interrupted (result {json.dumps(st.get('result'))})")
    return st


def parse_call_args(items: list[str]) -> dict:
    if not items:
        return {}
    if len(items) == 1 and items[0].lstrip().startswith("{"):
        obj = json.loads(items[0])
        if not isinstance(obj, dict):
            raise ValueError("a JSON argument must be an object")
        return obj
    if len(items) == 1 and "=" not in items[0]:
        return {"value": _json_or_str(items[0])}
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ValueError(f"argument {item!r} is not key=value")
        out[key] = _json_or_str(value)
    return out


def _json_or_str(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


if __name__ == "__main__":
    sys.exit(main())
