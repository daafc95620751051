"""`medagv-viz replay`: re-run a recorded session headless and check its hash."""

from __future__ import annotations

import argparse

from medagv_viz.cli._common import UsageError, print_json
from medagv_viz.cli.simulate import outcome_dict
from medagv_viz.sessions import Replayer, SessionFormatError, load_session


def add_replay_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="re-run a recorded session headless")
    p.add_argument("session", help="a session log (.jsonl, or a crashed run's .jsonl.part)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_replay)


def run_replay(args: argparse.Namespace) -> int:
    try:
        session = load_session(args.session)
        replayer = Replayer(session)
    except SessionFormatError as exc:
        raise UsageError(str(exc)) from None
    outcome = replayer.run()
    out = outcome_dict(replayer.simulation, outcome)
    recorded = (session.end_outcome or {}).get("trajectory_sha256")
    out["recorded_sha256"] = recorded
    out["matches_recording"] = None if recorded is None else recorded == outcome.trajectory_sha256
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            print(f"{key}: {value}")
        if recorded is None:
            print("note: the log has no end line (a cut-off recording); replayed its prefix")
    return 1 if out["matches_recording"] is False else 0
