#!/usr/bin/python3
"""Queries heights along a straight line of points from a vtim server.

Example (against the demo terrain):
    /usr/bin/python3 tools/python/vtim_query_line.py --target 127.0.0.1:50051 \
        --terrain demo --from 10 150 --to 390 150 --points 20

Prints one row per point: x, y, height, change in height, normal z, RCI, USCS.
Uses Debian's python3-grpcio and stubs generated from proto/ at build time
(build/python; --stubs names another folder).

A server started with --tls-cert and --tokens (docs/API.md, "Security"):
    /usr/bin/python3 tools/python/vtim_query_line.py --target 127.0.0.1:50051 \
        --ca ca.pem --token-file my-read-token.txt
"""
import argparse
import os
import sys


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    default_stubs = os.path.normpath(os.path.join(here, "..", "..", "build", "python"))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--target", default="127.0.0.1:50051", help="server address HOST:PORT")
    parser.add_argument("--terrain", default=None, help="terrain name (default: the first one)")
    parser.add_argument("--from", dest="start", nargs=2, type=float, metavar=("X", "Y"),
                        help="first point, world coordinates (default: across the terrain's middle)")
    parser.add_argument("--to", dest="end", nargs=2, type=float, metavar=("X", "Y"))
    parser.add_argument("--points", type=int, default=11, help="number of points on the line")
    parser.add_argument("--stubs", default=default_stubs, help="folder with the generated vtim Python stubs")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per call")
    parser.add_argument("--ca", help="PEM file of the CA that signed the server's certificate: connect with TLS")
    parser.add_argument("--token", help="token sent as 'authorization: Bearer TOKEN' (needs --ca)")
    parser.add_argument("--token-file", help="file whose first line is the token (not shown by ps, unlike --token)")
    args = parser.parse_args()
    if args.points < 1:
        parser.error("--points must be at least 1")
    token = args.token
    if args.token_file:
        try:
            with open(args.token_file) as f:
                token = f.readline().strip()
        except OSError as e:
            parser.error(f"--token-file {args.token_file}: {e.strerror}")
    if token and not args.ca:
        parser.error("--token needs --ca: tokens are sent over TLS only")
    root_certificates = None
    if args.ca:
        try:
            with open(args.ca, "rb") as f:
                root_certificates = f.read()
        except OSError as e:
            parser.error(f"--ca {args.ca}: {e.strerror}")

    sys.path.insert(0, args.stubs)
    try:
        import grpc
        from vtim.v1 import terrain_pb2, terrain_pb2_grpc
    except ImportError as e:
        sys.exit(f"vtim_query_line: {e} (run with /usr/bin/python3; build the project for the stubs in {args.stubs})")

    options = [("grpc.max_receive_message_length", 64 << 20)]
    if args.ca:
        credentials = grpc.ssl_channel_credentials(root_certificates=root_certificates)
        if token:
            # Sends "authorization: Bearer TOKEN" with every call, over TLS only.
            credentials = grpc.composite_channel_credentials(credentials, grpc.access_token_call_credentials(token))
        channel = grpc.secure_channel(args.target, credentials, options=options)
    else:
        channel = grpc.insecure_channel(args.target, options=options)
    stub = terrain_pb2_grpc.TerrainStub(channel)
    try:
        terrains = stub.ListTerrains(terrain_pb2.ListTerrainsRequest(), timeout=args.timeout).terrains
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
        reply = stub.Query(terrain_pb2.QueryRequest(terrain=info.name, x=xs, y=ys), timeout=args.timeout)
    except grpc.RpcError as err:
        sys.exit(f"vtim_query_line: {err.code().name}: {err.details()}")

    print(f"# terrain '{info.name}' ({info.crs}), {n} points from ({start[0]:.3f}, {start[1]:.3f}) "
          f"to ({end[0]:.3f}, {end[1]:.3f})")
    print("x,y,height,height_change,normal_z,rci,uscs")
    for i in range(n):
        uscs = terrain_pb2.UscsClass.Name(reply.uscs[i]).replace("USCS_", "")
        print(f"{xs[i]:.3f},{ys[i]:.3f},{reply.height[i]:.4f},{reply.height_change[i]:.4f},"
              f"{reply.normal_z[i]:.5f},{reply.rci[i]:.1f},{uscs}")


if __name__ == "__main__":
    main()
