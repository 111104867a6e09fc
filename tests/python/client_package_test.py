#!/usr/bin/python3
"""The vtim Python package (clients/python) installed into a fresh virtual environment
and driven against a real vtim-server: the generated stubs are inside the package;
queries, steps (unary and streamed, the sequence echoed), loads and regions answer
numpy arrays and take them; snapshots; every failure is a VtimError with the gRPC
code and the server's message; without numpy the same calls answer lists; and the
example scripts of tools/python run on the package.

Run by ctest with /usr/bin/python3; the checks themselves run inside the virtual
environment (this file again, with --inside).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile
import time


def demo_height(x, y):
    # tools/import/demo_terrain.cc: DemoBaseHeight
    return (100.0 + 3.0 * math.sin(2 * math.pi * x / 180.0) * math.cos(2 * math.pi * y / 140.0)
            + 1.5 * math.sin(2 * math.pi * (x + y) / 90.0) + 0.01 * x)


def inside(address, failures):
    """The checks, in the virtual environment, against the server at `address`."""
    import numpy as np
    import vtim

    def check(condition, message):
        if not condition:
            failures.append(message)

    check("site-packages" in vtim.__file__, f"vtim is imported from {vtim.__file__}, not the environment")
    import vtim.v1.terrain_pb2 as pb
    check(os.path.dirname(pb.__file__) == os.path.join(os.path.dirname(vtim.__file__), "v1"),
          f"the stubs are not inside the package: {pb.__file__}")

    client = vtim.connect(address)
    names = [t.name for t in client.list_terrains()]
    check(names == ["demo"], f"list_terrains: {names}")

    # Batched queries: numpy in, numpy out.
    x, y = np.array([5.0, 100.0, 390.0]), np.array([60.0, 70.0, 80.0])
    q = client.query("demo", x, y)
    check(isinstance(q.height, np.ndarray) and q.height.shape == (3,), f"query height: {q.height!r}")
    check(q.normal.shape == (3, 3) and np.all(q.normal[:, 2] > 0.9), f"query normal: {q.normal!r}")
    for i in range(3):
        check(abs(q.height[i] - demo_height(x[i], y[i])) < 1e-3, f"height {i}: {q.height[i]}")
        check(abs(q.rci[i] - (40 + 120 * x[i] / 400)) < 0.2, f"rci {i}: {q.rci[i]}")
    check(all(u in ("CL", "SM") for u in q.uscs), f"uscs: {q.uscs}")
    only = client.query("demo", x, y, vtim.Query.HEIGHT)
    check(only.height.shape == (3,) and len(only.rci) == 0, "query with HEIGHT only answered other fields")

    # A session: an (n, 13) array of wheel states, unary then streamed.
    tire = vtim.Tire(rings=12, elements=72, radial_stiffness=5000)
    with client.open_session("demo", wheels=[vtim.Wheel(tire, "left")], name="package test") as session:
        check(session.elements == [12 * 72], f"elements: {session.elements}")
        ground = client.query("demo", [60.0], [40.0], vtim.Query.HEIGHT).height[0]
        state = np.zeros((1, 13))
        state[0, :4] = (60.0, 40.0, ground + 0.4572 - 0.03, 1.0)
        state[0, vtim.WHEEL_STATE_COLUMNS.index("vx")] = 0.5
        state[0, vtim.WHEEL_STATE_COLUMNS.index("wy")] = 0.5 / 0.43
        r = session.step(0.02, state, sequence=7)
        check(r.sequence == 7, f"unary step echoed sequence {r.sequence}")
        check(r.force.shape == (1, 3) and r.force[0, 2] > 1000, f"unary step force {r.force!r}")
        check(r.contacts[0] > 0 and r.energy > 0, f"unary step contacts {r.contacts}, energy {r.energy}")
        first = r.step
        for k in (8, 9, 10):
            state[0, 0] += 0.01
            r = session.stream_step(0.02, state, sequence=k)
            check(r.sequence == k and r.step == first + k - 7, f"stream step {k}: sequence {r.sequence}, step {r.step}")
            check(r.force[0, 2] > 1000, f"stream step {k}: fz {r.force[0, 2]}")
        r = session.step(0.02, [vtim.WheelState(x=60.05, y=40.0, z=ground + 0.4572 - 0.03, vx=0.5, wy=0.5 / 0.43)])
        check(r.sequence == 11 and r.force[0, 2] > 1000,
              f"a step of WheelState objects without a sequence: sequence {r.sequence} (not 11, one after the last)")
        check(client.stats().sessions == 1, "the session is not counted open")
    check(client.stats().sessions == 0, "leaving `with` did not close the session")

    # Steps without a sequence are numbered 1, 2, 3, ... in each session.
    air = np.array([[60.0, 40.0, 200.0, 1.0] + [0.0] * 9])
    with client.open_session("demo", wheels=[tire]) as a, client.open_session("demo", wheels=[tire]) as b:
        got = [a.step(0.02, air).sequence, a.stream_step(0.02, air).sequence, a.step(0.02, air).sequence,
               b.step(0.02, air).sequence]
        check(got == [1, 2, 3, 1], f"sequences without one given: {got} (not [1, 2, 3, 1])")
        # A refused step took no number; loads share the count.
        try:
            a.step(2.0, air)
            failures.append("a step of dt 2 s was accepted")
        except vtim.VtimError as e:
            check(e.code == "INVALID_ARGUMENT", f"dt 2 s: {e}")
        got = [a.step(0.02, air).sequence,
               a.apply_loads(0.01, [vtim.SurfaceLoad(x=80, y=50, fz=100, area=0.01)]).sequence,
               a.stream_step(0.02, air).sequence]
        check(got == [4, 5, 6], f"after a refused step: {got} (not [4, 5, 6])")

    # The connection cut under a session (a proxy refuses connections for 150 ms): the
    # step is sent again with the same sequence and applied once; without retries it fails.
    from vtim_test_support import TcpProxy
    import threading
    import grpc
    proxy = TcpProxy(int(address.rsplit(":", 1)[1]))
    for retries in (3, 0):
        via = vtim.connect(f"127.0.0.1:{proxy.port}", step_retries=retries, retry_backoff=0.3)
        with via.open_session("demo", wheels=[tire]) as s:
            s.step(0.02, air)
            s.stream_step(0.02, air)
            before = client.stats().steps
            for stream in (False, True):
                proxy.cut()
                timer = threading.Timer(0.15, proxy.restore)
                timer.start()
                try:
                    r = (s.stream_step if stream else s.step)(0.02, air)
                    check(retries > 0 and r.sequence == (4 if stream else 3),
                          f"retries {retries}, stream {stream}: answered sequence {r.sequence}")
                except vtim.VtimError as e:
                    check(retries == 0 and e.code == "UNAVAILABLE", f"retries {retries}, stream {stream}: {e}")
                timer.join()
            if retries:
                check(client.stats().steps == before + 2, f"{client.stats().steps - before} steps for 2 retried ones")
            else:  # the session closes once the channel is back (gRPC may be waiting out its backoff)
                grpc.channel_ready_future(via._channel).result(timeout=30)
        via.close()

    # Loads: an (n, 4) array x, y, fz, area; the rut seen by query and read_region.
    plate = client.open_session("demo", name="plate")
    loads = np.array([[80.05 + 0.1 * (i % 2), 50.05 + 0.1 * (i // 2), 3000.0, 0.01] for i in range(4)])
    for _ in range(10):
        lr = plate.apply_loads(0.05, loads)
    check(lr.sinkage.shape == (4,) and np.all(lr.sinkage > 1e-4), f"load sinkage {lr.sinkage!r}")
    change = client.query("demo", [80.05], [50.05], vtim.Query.HEIGHT_CHANGE).height_change[0]
    check(abs(change + lr.sinkage[0]) < 0.2 * lr.sinkage[0], f"height change {change} vs sinkage {lr.sinkage[0]}")
    tiles = client.read_region("demo", (79.5, 49.5, 80.7, 50.7))
    check(len(tiles) > 0, "read_region answered no tile")
    if tiles:
        t = tiles[0]
        check(t.height_change.shape == (t.columns_y, t.columns_x), f"height_change shape {t.height_change.shape}")
        check(t.density.shape == (t.columns_y, t.columns_x, t.layers), f"density shape {t.density.shape}")
        deepest = min(float(tile.height_change.min()) for tile in tiles)
        check(abs(deepest + lr.max_sinkage) < 0.2 * lr.max_sinkage, f"deepest {deepest} vs {lr.max_sinkage}")
    check(client.checkpoint() == lr.step, "checkpoint did not answer the last step")

    # Snapshots: back to pristine.
    client.create_snapshot("demo", "pressed")
    snapshots = [s.name for s in client.list_snapshots("demo")]
    check("pressed" in snapshots, f"the snapshot is not listed: {snapshots}")
    client.reset_to_snapshot("demo", "pristine")
    change = client.query("demo", [80.05], [50.05], vtim.Query.HEIGHT_CHANGE).height_change[0]
    check(change == 0.0, f"after reset to pristine the height change is {change}")

    # Errors: the gRPC code and the server's message.
    def error_of(fn, *args):
        try:
            fn(*args)
        except vtim.VtimError as e:
            return e
        return None

    e = error_of(client.query, "demo", [-50.0], [10.0])
    check(e is not None and e.code == "OUT_OF_RANGE" and "outside" in e.details and str(e).startswith("Query: "),
          f"query outside the extent: {e!r}")
    e = error_of(plate.apply_loads, 0.01, [vtim.SurfaceLoad(x=80, y=50, fz=100, area=0)])
    check(e is not None and e.code == "INVALID_ARGUMENT" and "loads[0].area must be in [1e-12, 1] m^2" in e.details,
          f"a load of area 0: {e!r}")
    e = error_of(plate.step, 2.0, [])
    check(e is not None and e.code == "INVALID_ARGUMENT" and "dt" in e.details, f"dt = 2 s: {e!r}")
    try:
        plate.apply_loads(0.01, np.zeros((1, 13)))
        failures.append("a load row of 13 columns was accepted")
    except ValueError as v:
        check("at most 12" in str(v), f"a load row of 13 columns: {v}")
    plate.close()
    e = error_of(plate.apply_loads, 0.01, loads)
    check(e is not None and e.code == "FAILED_PRECONDITION", f"apply_loads on a closed session: {e!r}")
    start = time.time()
    try:
        vtim.connect("127.0.0.1:1", connect_timeout=2)
        failures.append("connect to 127.0.0.1:1 succeeded")
    except vtim.VtimError as err:
        check(err.code == "UNAVAILABLE" and "127.0.0.1:1" in err.details, f"connect to nothing: {err}")
    check(time.time() - start < 20, "connect to nothing took too long")
    try:
        vtim.connect(address, token="secret")
        failures.append("a token without TLS was accepted")
    except ValueError as v:
        check("needs TLS" in str(v), str(v))
    try:
        vtim.connect(address, ca_file="/nonexistent/ca.pem")
        failures.append("a missing ca_file was accepted")
    except ValueError as v:
        check("ca_file /nonexistent/ca.pem" in str(v), str(v))
    client.close()


def without_numpy(address, failures):
    """The same wrapper where numpy cannot be imported: lists."""
    sys.modules["numpy"] = None  # import numpy now raises ImportError
    import vtim
    client = vtim.connect(address)
    q = client.query("demo", [5.0, 100.0], [60.0, 70.0])
    if not isinstance(q.height, list) or len(q.height) != 2 or abs(q.height[0] - demo_height(5, 60)) > 1e-3:
        failures.append(f"without numpy, query height is {q.height!r}")
    if not isinstance(q.normal, list) or len(q.normal[0]) != 3:
        failures.append(f"without numpy, query normal is {q.normal!r}")
    with client.open_session("demo") as plate:
        loads = [[120.05 + 0.1 * (i % 2), 50.05 + 0.1 * (i // 2), 3000.0, 0.01] for i in range(4)]
        for _ in range(10):
            r = plate.apply_loads(0.05, loads)
        if not isinstance(r.sinkage, list) or len(r.sinkage) != 4 or not r.sinkage[0] > 0:
            failures.append(f"without numpy, load sinkage is {r.sinkage!r}")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--inside", help="run the checks against this address (in the virtual environment)")
    p.add_argument("--without-numpy", action="store_true")
    p.add_argument("--bin")
    p.add_argument("--package", help="clients/python")
    p.add_argument("--tools", help="tools/python")
    p.add_argument("--gully", help="the gully DEM (shared/data/dem/west_bijou_gully.asc)")
    a = p.parse_args()
    failures = []
    if a.inside:
        (without_numpy if a.without_numpy else inside)(a.inside, failures)
        print("\n".join(failures))
        sys.exit(1 if failures else 0)

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from vtim_test_support import make_venv, start_server, stop_server
    with tempfile.TemporaryDirectory() as tmp:
        python = make_venv(tmp, a.package)
        db = os.path.join(tmp, "demo.sqlite")
        subprocess.run([os.path.join(a.bin, "vtim-import"), "demo", "--db", db], check=True, capture_output=True)
        server, port = start_server(a.bin, db)
        try:
            for extra in ([], ["--without-numpy"]):
                out = subprocess.run([python, os.path.abspath(__file__), "--inside", f"127.0.0.1:{port}"] + extra,
                                     capture_output=True, text=True, timeout=240,
                                     env=dict(os.environ, PYTHONPATH=os.path.dirname(os.path.abspath(__file__))))
                if out.returncode != 0:
                    failures.append(f"checks {extra}: {out.stdout}{out.stderr}")
            stop_server(server, failures)
        finally:
            if server.poll() is None:
                server.kill()

        # tools/python/vtim_inspect_example.py on the package: a demo and the gully.
        db = os.path.join(tmp, "inspect.sqlite")
        subprocess.run([os.path.join(a.bin, "vtim-import"), "demo", "--db", db], check=True, capture_output=True)
        subprocess.run([os.path.join(a.bin, "vtim-import"), "dem", "--db", db, "--terrain", "gully", "--file", a.gully,
                        "--epsg", "26913", "--rci", "80", "--uscs", "SM"], check=True, capture_output=True)
        server, port = start_server(a.bin, db)
        try:
            out = subprocess.run([python, os.path.join(a.tools, "vtim_inspect_example.py"), f"127.0.0.1:{port}"],
                                 capture_output=True, text=True, timeout=240)
            if out.returncode != 0:
                failures.append(f"vtim_inspect_example.py failed: {out.stdout}{out.stderr}")
            stop_server(server, failures)
        finally:
            if server.poll() is None:
                server.kill()
        summary = subprocess.run([os.path.join(a.bin, "vtim-inspect"), "summary", "--db", db],
                                 capture_output=True, text=True)
        if "first-metre" not in summary.stdout:
            failures.append(f"vtim-inspect summary shows no snapshot first-metre:\n{summary.stdout}{summary.stderr}")
    if failures:
        print("\n".join(failures))
        print("0 passed, 1 failed")
        sys.exit(1)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
