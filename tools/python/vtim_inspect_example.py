#!/usr/bin/python3
"""Gives vtim-inspect something to show (docs/TOOLS.md): drives a two-wheel axle 2 m
east over the demo terrain, with a snapshot "first-metre" after the first metre, and
presses a 30 cm square of loads into the terrain "gully" (EPSG:26913). Then a
checkpoint writes it all; the square's session stays open.

    python tools/python/vtim_inspect_example.py 127.0.0.1:50051

Uses the vtim package (pip install ./clients/python; docs/API.md, "Python: the vtim package").
"""
import sys

import vtim

client = vtim.connect(sys.argv[1])
tire = vtim.Tire(preset="paper", rings=12, elements=72, radial_stiffness=5000)
axle = client.open_session("demo", wheels=[tire, tire], name="doc axle")


def ground(x, y):
    return client.query("demo", [x], [y], vtim.Query.UNDISTURBED_HEIGHT).undisturbed_height[0]


def drive(x0, steps):                    # 2 cm a step at 1 m/s, hubs 4 cm below the ground
    for k in range(steps):
        x = x0 + 0.02 * k
        axle.step(0.02, [vtim.WheelState(x=x, y=y, z=ground(x, y) + 0.4572 - 0.04, vx=1.0, wy=1.0 / 0.43)
                         for y in (40.0, 41.8)])


drive(60.0, 50)
client.create_snapshot("demo", "first-metre")
drive(61.0, 50)
axle.close()

plate = client.open_session("gully", name="doc plate")
x0, y0 = 559766.5, 4380351.5             # world m, EPSG:26913
loads = [vtim.SurfaceLoad(x=x0 - 0.125 + 0.05 * i, y=y0 - 0.125 + 0.05 * j, area=0.0025, fz=0.0025 * 300e3)
         for j in range(6) for i in range(6)]
for k in range(20):
    plate.apply_loads(0.05, loads)
client.checkpoint()                      # the plate's session stays open
