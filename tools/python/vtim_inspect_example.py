#!/usr/bin/python3
"""Gives vtim-inspect something to show (docs/TOOLS.md): drives a two-wheel axle 2 m
east over the demo terrain, with a snapshot "first-metre" after the first metre, and
presses a 30 cm square of loads into the terrain "gully" (EPSG:26913). Then a
checkpoint writes it all; the square's session stays open.

    /usr/bin/python3 tools/python/vtim_inspect_example.py 127.0.0.1:50051

Run from the repository root (the stubs are in build/python).
"""
import sys
sys.path.insert(0, "build/python")
import grpc
from vtim.v1 import terrain_pb2 as pb, terrain_pb2_grpc

stub = terrain_pb2_grpc.TerrainStub(grpc.insecure_channel(sys.argv[1]))
tire = pb.TireSpec(preset="paper", rings=12, elements=72, radial_stiffness=5000)
axle = stub.OpenSession(pb.OpenSessionRequest(
    name="doc axle", terrain="demo", wheels=[pb.WheelSpec(tire=tire), pb.WheelSpec(tire=tire)]), timeout=10).session

def ground(x, y):
    q = pb.QueryRequest(terrain="demo", x=[x], y=[y], fields=pb.QUERY_FIELD_UNDISTURBED_HEIGHT)
    return stub.Query(q, timeout=10).undisturbed_height[0]

def drive(x0, steps):                    # 2 cm a step at 1 m/s, hubs 4 cm below the ground
    for k in range(steps):
        x = x0 + 0.02 * k
        wheels = [pb.WheelState(x=x, y=y, z=ground(x, y) + 0.4572 - 0.04, qw=1, vx=1.0, wy=1.0 / 0.43)
                  for y in (40.0, 41.8)]
        stub.StepWheels(pb.StepWheelsRequest(session=axle, dt=0.02, wheels=wheels), timeout=10)

drive(60.0, 50)
stub.CreateSnapshot(pb.CreateSnapshotRequest(terrain="demo", name="first-metre"), timeout=10)
drive(61.0, 50)
stub.CloseSession(pb.CloseSessionRequest(session=axle), timeout=10)

plate = stub.OpenSession(pb.OpenSessionRequest(name="doc plate", terrain="gully"), timeout=10).session
x0, y0 = 559766.5, 4380351.5             # world m, EPSG:26913
loads = [pb.SurfaceLoad(x=x0 - 0.125 + 0.05 * i, y=y0 - 0.125 + 0.05 * j, area=0.0025, fz=0.0025 * 300e3)
         for j in range(6) for i in range(6)]
for k in range(20):
    stub.ApplyLoads(pb.ApplyLoadsRequest(session=plate, dt=0.05, loads=loads), timeout=10)
stub.Checkpoint(pb.CheckpointRequest(), timeout=10)   # the plate's session stays open
