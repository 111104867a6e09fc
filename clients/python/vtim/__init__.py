"""vtim: a client of the vtim deformable-terrain server (docs/API.md, "Python: the vtim package").

    import vtim
    client = vtim.connect("127.0.0.1:50051")
    heights = client.query("demo", [10.0, 20.0], [50.0, 50.0]).height
    with client.open_session("demo", wheels=[vtim.Tire()]) as session:
        result = session.step(0.001, [vtim.WheelState(x=60, y=40, z=101.2, vx=1, wy=1 / 0.4572)])

The generated stubs are vtim.v1.terrain_pb2 and vtim.v1.terrain_pb2_grpc.
"""
from .client import (Client, Session, VtimError, connect, Tire, Wheel, WheelState, SurfaceLoad, QueryResult,
                     StepResult, LoadsResult, RegionTile, Query, Region, WHEEL_STATE_COLUMNS, SURFACE_LOAD_COLUMNS)

__all__ = ["Client", "Session", "VtimError", "connect", "Tire", "Wheel", "WheelState", "SurfaceLoad", "QueryResult",
           "StepResult", "LoadsResult", "RegionTile", "Query", "Region", "WHEEL_STATE_COLUMNS",
           "SURFACE_LOAD_COLUMNS"]
__version__ = "0.1.0"
