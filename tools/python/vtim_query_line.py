#!/usr/bin/python3
"""Queries heights along a straight line of points from a vtim server.

Example (against the demo terrain):
    python tools/python/vtim_query_line.py --target 127.0.0.1:50051 \
        --terrain demo --from 10 150 --to 390 150 --points 20

Prints one row per point: x, y, height, change in height, normal z, RCI, USCS.
Uses the vtim package (`pip install ./clients/python` into a virtual environment made
with `/usr/bin/python3 -m venv --system-site-packages`; docs/API.md, "Python: the vtim package").

A server started with --tls-cert and --tokens (docs/API.md, "Security"):
    python tools/python/vtim_query_line.py --target 127.0.0.1:50051 \
        --ca ca.pem --token-file my-read-token.txt
"""
import argparse
import sys


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--target", default="127.0.0.1:50051", help="server address HOST:PORT")
    parser.add_argument("--terrain", default=None, help="terrain name (default: the first one)")
    parser.add_argument("--from", dest="start", nargs=2, type=float, metavar=("X", "Y"),
                        help="first point, world coordinates (default: across the terrain's middle)")
    parser.add_argument("--to", dest="end", nargs=2, type=float, metavar=("X", "Y"))
    parser.add_argument("--points", type=int, default=11, help="number of points on the line")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per call")
    parser.add_argument("--ca", help="PEM file of the CA that signed the server's certificate: connect with TLS")
    parser.add_argument("--token", help="token sent as 'authorization: Bearer TOKEN' (needs --ca)")
    parser.add_argument("--token-file", help="file whose first line is the token (not shown by ps, unlike --token)")
    args = parser.parse_args()
    if args.points < 1:
        parser.error("--points must be at least 1")
    if (args.token or args.token_file) and not args.ca:
        parser.error("--token needs --ca: tokens are sent over TLS only")
    try:
        import vtim
    except ImportError as e:
        sys.exit(f"vtim_query_line: {e} (install the package: pip install ./clients/python)")
    try:
        client = vtim.connect(args.target, ca_file=args.ca, token=args.token, token_file=args.token_file,
                              timeout=args.timeout, connect_timeout=args.timeout)
    except ValueError as e:  # an unreadable --ca or --token-file, named
        parser.error(str(e).replace("ca_file", "--ca").replace("token_file", "--token-file"))
    except vtim.VtimError as err:
        sys.exit(f"vtim_query_line: {err.code}: {err.details}")
    try:
        terrains = client.list_terrains()
        if not terrains:
            sys.exit("vtim_query_line: the server has no terrains")
        info = next((t for t in terrains if t.name == args.terrain), None) if args.terrain else terrains[0]
        if info is None:
            sys.exit(f"vtim_query_line: no terrain named '{args.terrain}'")
        e = info.extent
        start = args.start or (e.min_x, 0.5 * (e.min_y + e.max_y))
        end = args.end or (e.max_x, 0.5 * (e.min_y + e.max_y))
        n = args.points
        xs = [start[0] + (end[0] - start[0]) * i / max(n - 1, 1) for i in range(n)]
        ys = [start[1] + (end[1] - start[1]) * i / max(n - 1, 1) for i in range(n)]
        reply = client.query(info.name, xs, ys)
    except vtim.VtimError as err:
        sys.exit(f"vtim_query_line: {err.code}: {err.details}")

    print(f"# terrain '{info.name}' ({info.crs}), {n} points from ({start[0]:.3f}, {start[1]:.3f}) "
          f"to ({end[0]:.3f}, {end[1]:.3f})")
    print("x,y,height,height_change,normal_z,rci,uscs")
    for i in range(n):
        print(f"{xs[i]:.3f},{ys[i]:.3f},{reply.height[i]:.4f},{reply.height_change[i]:.4f},"
              f"{reply.normal[i][2]:.5f},{reply.rci[i]:.1f},{reply.uscs[i]}")


if __name__ == "__main__":
    main()
