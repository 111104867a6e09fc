#!/usr/bin/python3
"""A simulator's own tire on vtim, in Python: the rigid wheel of examples/cpp/rigid_wheel.cc
(radius 0.4 m, width 0.3 m, 800 kg, driven at 20 % slip, 0.3 m/s east). Its contact patch
is computed here and sent each step as surface loads (ApplyLoads); the soil's answer is
fed back: the deepest sinkage under the patch sets how deep the wheel rides (and the
next patch's length), the loads' shear forces are its thrust, and the step's compaction
energy per metre travelled its compaction resistance (docs/API.md, "Your own tire").
Same arithmetic as the C++ example, so on the same fresh database both print the same.

    python rigid_wheel.py [HOST:PORT] [TERRAIN] [X Y]     (needs `pip install ./clients/python`)
"""
import math
import sys

import vtim

RADIUS, WIDTH, MASS, GRAVITY = 0.4, 0.3, 800.0, 9.81   # m, m, kg, m/s^2
SPEED, SLIP, DT = 0.3, 0.2, 0.01                       # m/s, -, s
MIN_CONTACT_LENGTH = 0.05                              # m, the patch of a wheel that has not sunk yet
ALONG, ACROSS = 6, 3                                   # patch elements
STEPS = 300                                            # 0.9 m; the last 100 steps are averaged


def patch(xc, yc, sinkage, last_shear):
    """The front half of the contact, from under the axle (d = 0) to where the rim
    enters the soil, d = sqrt(2 R z - z^2) ahead; uniform pressure; each element's
    Janosi shear displacement is the slip accumulated since it entered."""
    z = min(sinkage, RADIUS)
    length = max(math.sqrt(2 * RADIUS * z - z * z), MIN_CONTACT_LENGTH)
    loads = []
    for i in range(ALONG):
        for j in range(ACROSS):
            d = (i + 0.5) / ALONG * length
            loads.append(vtim.SurfaceLoad(
                x=xc + d, y=yc + ((j + 0.5) / ACROSS - 0.5) * WIDTH,
                area=length * WIDTH / (ALONG * ACROSS), fz=MASS * GRAVITY / (ALONG * ACROSS),
                shear_x=-SLIP * (length - d),        # the tread moves back over the soil
                slip_x=-SLIP * SPEED * DT,
                fx=-last_shear[i * ACROSS + j] if last_shear is not None else 0.0))
    return loads


def main():
    address = sys.argv[1] if len(sys.argv) > 1 else "127.0.0.1:50051"
    terrain = sys.argv[2] if len(sys.argv) > 2 else "demo"
    try:
        client = vtim.connect(address)
        e = client.terrain_info(terrain).extent
        x = float(sys.argv[3]) if len(sys.argv) > 4 else 0.5 * (e.min_x + e.max_x)
        y = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5 * (e.min_y + e.max_y)
        x0 = x
        sinkage, last_shear, mean = 0.0, None, [0.0, 0.0, 0.0, 0.0]
        with client.open_session(terrain, name="rigid_wheel example") as session:   # no wheels: loads only
            for k in range(STEPS):
                r = session.apply_loads(DT, patch(x, y, sinkage, last_shear))
                # The soil's answer, back into the wheel.
                sinkage = max(float(s) for s in r.sinkage)
                thrust = 0.0
                for f in r.shear_force:
                    thrust += float(f)
                bulldozing = 0.0
                for f in r.bulldozing_force:
                    bulldozing += float(f)
                compaction = r.total_vertical_energy / (SPEED * DT)   # J per m of travel = N
                last_shear = [float(f) for f in r.shear_force]
                x += SPEED * DT
                if k % 50 == 0:
                    ground = client.query(terrain, [x], [y], vtim.Query.HEIGHT).height[0]
                    print(f"t {k * DT:.2f} s: sinkage {sinkage * 1e3:.2f} mm, axle z {ground + RADIUS:.4f} m, "
                          f"thrust {thrust:.1f} N, compaction resistance {compaction:.1f} N")
                if k >= STEPS - 100:
                    for i, v in enumerate((sinkage, thrust, compaction, bulldozing)):
                        mean[i] += v / 100
        # The rut the wheel left over its last 0.25 m, in one batch of 10 points.
        changes = client.query(terrain, [x - 0.3 + 0.025 * i for i in range(10)], [y] * 10,
                               vtim.Query.HEIGHT_CHANGE).height_change
        rut = 0.0
        for h in changes:
            rut += float(h) / 10
    except vtim.VtimError as err:
        sys.exit(f"rigid_wheel: {err}")
    print(f"steady: sinkage {mean[0]:.6f} m, thrust {mean[1]:.4f} N, compaction resistance {mean[2]:.4f} N, "
          f"bulldozing {mean[3]:.4f} N, drawbar pull {mean[1] - mean[2] - mean[3]:.4f} N, rut {rut:.6f} m (from x {x0:.2f} m)")


if __name__ == "__main__":
    main()
