#!/usr/bin/env python3
"""The Python client (clients/python) on two shared vtim-servers of one PostgreSQL
terrain that tests/server/multiserver_test.cc started (--a, --b: their addresses; A
has just stepped the ground at (100.1, 100.05) and owns it). Installs the package
into a fresh virtual environment and runs itself inside it (--inside):
  - follow_owner=0: apply_loads through B raises VtimError ABORTED whose .owner is A;
  - the default: the session moves to A, the step is applied there once with its
    number, and the next one goes there directly.
Exit status 0 when every check held; the failures on stderr otherwise."""
import argparse
import os
import subprocess
import sys
import tempfile


def patch(vtim, x, y):
    return [vtim.SurfaceLoad(x=x + 0.05 * i, y=y + 0.05 * j, area=0.0025, fz=0.0025 * 400e3)
            for j in range(4) for i in range(4)]


def inside(a, b):
    import vtim
    failures = []

    def check(ok, what):
        if not ok:
            failures.append(what)

    stay = vtim.connect(b, follow_owner=0)
    s = stay.open_session("demo", name="stays")
    try:
        s.apply_loads(0.05, patch(vtim, 100.1, 100.05))
        check(False, "a step on A's ground through B was applied")
    except vtim.VtimError as e:
        check(e.code == "ABORTED", f"code {e.code}, not ABORTED: {e}")
        check(e.owner == a, f"owner {e.owner!r}, not {a!r}")
        check(f"is owned by vtim-server {a}" in e.details, f"the message names no owner: {e.details}")
    check(s.address == b, "a session that may not follow moved")
    check(s.last_sequence == 0, f"the refused step took number {s.last_sequence}")

    moving = vtim.connect(b).open_session("demo", name="moves")
    first = moving.id
    r = moving.apply_loads(0.05, patch(vtim, 140.1, 140.05))  # B's own ground
    check(r.sequence == 1, f"first sequence {r.sequence}")
    r = moving.apply_loads(0.05, patch(vtim, 100.1, 100.05))
    check(r.sequence == 2, f"the followed step's sequence {r.sequence}, not 2")
    check(moving.address == a, f"the session is on {moving.address}, not the owner {a}")
    check(moving.moves == 1 and moving.id != first, "the session did not move once")
    r = moving.apply_loads(0.05, patch(vtim, 100.2, 100.05))
    check(r.sequence == 3 and moving.moves == 1, "the next step did not go to the owner directly")
    check(stay.stats().sessions == 1, "the moved session was not closed on B")
    moving.close()
    for f in failures:
        print("FAILED:", f, file=sys.stderr)
    return 1 if failures else 0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--package")
    p.add_argument("--a", required=True)
    p.add_argument("--b", required=True)
    p.add_argument("--inside", action="store_true")
    args = p.parse_args()
    if args.inside:
        return inside(args.a, args.b)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from vtim_test_support import make_venv
    with tempfile.TemporaryDirectory() as tmp:
        python = make_venv(tmp, args.package)
        return subprocess.run([python, os.path.abspath(__file__), "--inside", "--a", args.a, "--b", args.b]).returncode


if __name__ == "__main__":
    sys.exit(main())
