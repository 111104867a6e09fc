#!/usr/bin/python3
"""End-to-end test of the Python example client against a real vtim-server.

Installs the vtim package (clients/python) into a fresh virtual environment, builds
the demo terrain with vtim-import, starts vtim-server on a free loopback port,
runs tools/python/vtim_query_line.py along a line clear of the NURBS patches, checks
every printed height against the demo's formula and the RCI against its gradient,
then stops the server with SIGTERM and expects a clean exit. Then the same against a
server with TLS and tokens (certificates made here with the openssl command): the
example with --ca and --token-file gets the same rows, without a token it fails with
UNAUTHENTICATED. Run by /usr/bin/python3, which lacks the package, the example
fails and names the package to install (it has no path to build/python any more).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile

from vtim_test_support import make_certificates, make_venv, start_server, stop_server


def demo_height(x, y):
    # tools/import/demo_terrain.cc: DemoBaseHeight
    return (100.0 + 3.0 * math.sin(2 * math.pi * x / 180.0) * math.cos(2 * math.pi * y / 140.0)
            + 1.5 * math.sin(2 * math.pi * (x + y) / 90.0) + 0.01 * x)


def check_reflection(port):
    """Server reflection (grpc.reflection.v1alpha, the one gRPC 1.51 serves) lists the
    vtim service. The request is ServerReflectionRequest{list_services: ""}, field 7."""
    import grpc
    channel = grpc.insecure_channel(f"127.0.0.1:{port}")
    call = channel.stream_stream("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                 request_serializer=lambda b: b, response_deserializer=lambda b: b)
    replies = list(call(iter([b"\x3a\x00"]), timeout=10))
    channel.close()
    if not replies or b"vtim.v1.Terrain" not in replies[0]:
        return [f"reflection did not list vtim.v1.Terrain: {replies!r}"]
    if b"grpc.health.v1.Health" not in replies[0]:
        return [f"reflection did not list the health service: {replies!r}"]
    return []


def run_example(a, python, port, extra):
    return subprocess.run([python, a.example, "--target", f"127.0.0.1:{port}", "--terrain", "demo",
                           "--from", "5", "60", "--to", "395", "80", "--points", "14"] + extra,
                          capture_output=True, text=True, timeout=60)


def check_rows(out, failures):
    rows = [r for r in out.stdout.splitlines() if r and not r.startswith("#") and not r.startswith("x,")]
    if len(rows) != 14:
        failures.append(f"expected 14 rows, got {len(rows)}:\n{out.stdout}")
    for r in rows:
        x, y, h, dh, nz, rci, uscs = r.split(",")
        x, y, h, rci = float(x), float(y), float(h), float(rci)
        if abs(h - demo_height(x, y)) > 1e-3:
            failures.append(f"height at ({x}, {y}) is {h}, expected {demo_height(x, y):.4f}")
        if abs(rci - (40 + 120 * x / 400)) > 0.2:
            failures.append(f"RCI at x = {x} is {rci}")
        if uscs not in ("CL", "SM"):
            failures.append(f"USCS at ({x}, {y}) is {uscs}")
        if float(dh) != 0.0:
            failures.append(f"height change at ({x}, {y}) is {dh} on untouched soil")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", required=True)
    p.add_argument("--package", required=True, help="clients/python")
    p.add_argument("--example", required=True)
    a = p.parse_args()
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        python = make_venv(tmp, a.package)
        db = os.path.join(tmp, "demo.sqlite")
        subprocess.run([os.path.join(a.bin, "vtim-import"), "demo", "--db", db], check=True)
        server, port = start_server(a.bin, db, [])
        try:
            out = run_example(a, python, port, [])
            if out.returncode != 0:
                sys.exit(f"the example failed: {out.stderr}")
            check_rows(out, failures)
            print(out.stdout)
            failures += check_reflection(port)
            # No path hack to build/python: without the package the example says what to install.
            out = run_example(a, "/usr/bin/python3", port, [])
            if out.returncode == 0 or "pip install ./clients/python" not in out.stderr or "Traceback" in out.stderr:
                failures.append(f"without the vtim package the example did not ask for it: {out.stdout}{out.stderr}")
            stop_server(server, failures)
        finally:
            if server.poll() is None:
                server.kill()

        make_certificates(tmp)
        token = "py-example-Qw8Er4Ty6Ui2"
        with open(os.path.join(tmp, "tokens.txt"), "w") as f:
            f.write(f"read {token}\n")
        with open(os.path.join(tmp, "my-token.txt"), "w") as f:
            f.write(token + "\n")
        server, port = start_server(a.bin, db, ["--tls-cert", os.path.join(tmp, "server.pem"), "--tls-key",
                                                os.path.join(tmp, "server.key"), "--tokens",
                                                os.path.join(tmp, "tokens.txt")])
        try:
            ca = ["--ca", os.path.join(tmp, "ca.pem")]
            out = run_example(a, python, port, ca + ["--token-file", os.path.join(tmp, "my-token.txt")])
            if out.returncode != 0:
                failures.append(f"the example with --ca and --token-file failed: {out.stderr}")
            else:
                check_rows(out, failures)
            out = run_example(a, python, port, ca + ["--token", token])
            if out.returncode != 0:
                failures.append(f"the example with --ca and --token failed: {out.stderr}")
            out = run_example(a, python, port, ca)
            if out.returncode == 0 or "UNAUTHENTICATED" not in out.stderr:
                failures.append(f"the example without a token did not fail with UNAUTHENTICATED: {out.stderr}")
            stop_server(server, failures)
        finally:
            if server.poll() is None:
                server.kill()
    if failures:
        print("\n".join(failures))
        print("0 passed, 1 failed")
        sys.exit(1)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
