#!/usr/bin/python3
"""libvtim_client as a simulator author gets it: `cmake --install --component vtim_client`
into a fresh prefix, whose headers include nothing outside the standard library and
vtim/; examples/cpp built out of tree against it with find_package(vtim_client), and
fixed_step.cc again with pkg-config (shared) and against the static library; each run
against a real vtim-server (the fixed-step wheel settles where the tire carries its
weight). Then the own-tire examples: examples/cpp/rigid_wheel.cc and
examples/python/rigid_wheel.py (the package in a fresh virtual environment), each on a
fresh copy of one demo database, print the same lines, and what they print is
physically consistent: the wheel sinks, the rut left behind is as deep as the sinkage
fed back, the soil resists with compaction and answers the slip with thrust.
"""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile


def run(cmd, failures, what, **kw):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)
    if out.returncode != 0:
        failures.append(f"{what} failed ({out.returncode}): {' '.join(cmd)}\n{out.stdout}{out.stderr}")
    return out


def number(text, label):
    m = re.search(re.escape(label) + r" (-?[0-9.]+)", text)
    return float(m.group(1)) if m else float("nan")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", required=True)
    p.add_argument("--source", required=True)
    a = p.parse_args()
    sys.path.insert(0, os.path.join(a.source, "tests", "python"))
    from vtim_test_support import make_venv, start_server, stop_server
    bin_dir = os.path.join(a.build, "bin")
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        prefix = os.path.join(tmp, "prefix")
        if run(["cmake", "--install", a.build, "--prefix", prefix, "--component", "vtim_client"], failures,
               "cmake --install").returncode != 0:
            sys.exit("\n".join(failures))
        # The installed headers need nothing but the standard library and each other.
        include = os.path.join(prefix, "include")
        for root, _, files in os.walk(include):
            for f in files:
                for line in open(os.path.join(root, f)):
                    m = re.match(r'#include [<"]([^>"]+)[>"]', line)
                    if m and "/" in m.group(1) and not os.path.exists(os.path.join(include, m.group(1))):
                        failures.append(f"{f} includes {m.group(1)}, which is not installed")
        libdirs = [d for d in ("lib", "lib64") if os.path.isdir(os.path.join(prefix, d))]
        libdir = os.path.join(prefix, libdirs[0])
        for f in ("libvtim_client.a", "pkgconfig/vtim_client.pc", "cmake/vtim_client/vtim_clientConfig.cmake"):
            if not os.path.exists(os.path.join(libdir, f)):
                failures.append(f"{f} is not installed in {libdir}")

        examples = os.path.join(tmp, "examples")
        run(["cmake", "-S", os.path.join(a.source, "examples", "cpp"), "-B", examples, "-G", "Ninja",
             f"-DCMAKE_PREFIX_PATH={prefix}"], failures, "configuring examples/cpp")
        run(["cmake", "--build", examples], failures, "building examples/cpp")
        env = dict(os.environ, PKG_CONFIG_PATH=os.path.join(libdir, "pkgconfig"))
        flags = run(["pkg-config", "--cflags", "--libs", "vtim_client"], failures, "pkg-config", env=env).stdout.split()
        pc_binary = os.path.join(tmp, "fixed_step_pkgconfig")
        run(["g++", "-std=c++17", os.path.join(a.source, "examples", "cpp", "fixed_step.cc"), "-o", pc_binary,
             f"-Wl,-rpath,{libdir}"] + flags, failures, "building fixed_step.cc with pkg-config")
        static_flags = run(["pkg-config", "--static", "--cflags", "--libs", "vtim_client"], failures, "pkg-config --static",
                           env=env).stdout.split()
        static_binary = os.path.join(tmp, "fixed_step_static")
        static_flags = [f for f in static_flags if f != "-lvtim_client"]
        run(["g++", "-std=c++17", os.path.join(a.source, "examples", "cpp", "fixed_step.cc"), "-o", static_binary,
             os.path.join(libdir, "libvtim_client.a")] + static_flags, failures, "building fixed_step.cc statically")
        if failures:
            print("\n".join(failures))
            sys.exit(1)
        ldd = subprocess.run(["ldd", static_binary], capture_output=True, text=True).stdout
        if "vtim_client" in ldd:
            failures.append(f"the static build links libvtim_client.so:\n{ldd}")

        db = os.path.join(tmp, "demo.sqlite")
        subprocess.run([os.path.join(bin_dir, "vtim-import"), "demo", "--db", db], check=True, capture_output=True)
        for name in ("fresh-cpp.sqlite", "fresh-python.sqlite"):
            shutil.copy(db, os.path.join(tmp, name))

        server, port = start_server(bin_dir, db, ["--checkpoint-interval", "0"])
        try:
            for binary in (os.path.join(examples, "fixed_step"), pc_binary, static_binary):
                out = run([binary, f"127.0.0.1:{port}", "demo", "60", "40"], failures, os.path.basename(binary))
                print(out.stdout)
                fz, weight = number(out.stdout, "last 0.2 s:"), number(out.stdout, "(weight")
                if not abs(fz - weight) < 0.05 * weight:
                    failures.append(f"{binary}: the wheel's mean fz {fz} N is not its weight {weight} N")
                if not number(out.stdout, "; sinkage") > 0:
                    failures.append(f"{binary}: no sinkage:\n{out.stdout}")
            stop_server(server, failures)
        finally:
            if server.poll() is None:
                server.kill()

        python = make_venv(tmp, os.path.join(a.source, "clients", "python"))
        printed = {}
        for name, cmd in (("cpp", [os.path.join(examples, "rigid_wheel")]),
                          ("python", [python, os.path.join(a.source, "examples", "python", "rigid_wheel.py")])):
            server, port = start_server(bin_dir, os.path.join(tmp, f"fresh-{name}.sqlite"), ["--checkpoint-interval", "0"])
            try:
                printed[name] = run(cmd + [f"127.0.0.1:{port}", "demo", "20", "70"], failures, f"rigid_wheel ({name})").stdout
                stop_server(server, failures)
            finally:
                if server.poll() is None:
                    server.kill()
        print(printed["cpp"])
        if printed["cpp"] != printed["python"]:
            failures.append(f"the C++ and Python rigid wheels differ:\n{printed['cpp']}\n{printed['python']}")
        out = printed["cpp"]
        steady = next((l for l in out.splitlines() if l.startswith("steady:")), "")
        sinkage, rut = number(steady, "steady: sinkage"), number(steady, "rut")
        thrust, compaction = number(steady, "thrust"), number(steady, "compaction resistance")
        weight = 800 * 9.81
        # The first step in closed form: the wheel has not sunk, so its patch is the 5 cm
        # minimum, 6 x 3 elements of W/18 on A/18, element i with the Janosi shear
        # displacement 0.2 (L - d_i), d_i = (i + 0.5) L / 6; the soil at (20, 70) is CL
        # (docs/MODEL.md: c 8 kPa, phi 22 deg, K 0.01 m). Thrust = sum of tau A.
        c, phi, k, length, area = 8000.0, math.radians(22), 0.01, 0.05, 0.05 * 0.3
        closed = sum(3 * (c * area / 18 + weight / 18 * math.tan(phi)) *
                     (1 - math.exp(-0.2 * length * (1 - (i + 0.5) / 6) / k)) for i in range(6))
        first_thrust = number(out.splitlines()[0], "thrust")
        if not abs(first_thrust - closed) < 0.002 * closed:
            failures.append(f"the first step's thrust {first_thrust} N is not Janosi-Hanamoto's {closed:.1f} N")
        # The soil's Coulomb limit bounds the thrust at any slip: c A + W tan phi.
        limit = c * area + weight * math.tan(phi)
        if not thrust < limit:
            failures.append(f"the steady thrust {thrust} N exceeds the Coulomb limit {limit:.1f} N")
        if not 1e-4 < sinkage < 0.2:
            failures.append(f"steady sinkage {sinkage} m")
        if not abs(rut + sinkage) < 0.3 * sinkage:
            failures.append(f"the rut {rut} m behind the wheel is not the sinkage {sinkage} m fed back")
        if not 0 < compaction < weight:
            failures.append(f"compaction resistance {compaction} N")
        if not 0 < thrust < 2 * weight:
            failures.append(f"thrust {thrust} N")
        first = number(out, "t 0.00 s: sinkage")
        if not first < sinkage * 1e3:
            failures.append(f"the wheel did not sink further after its first step ({first} mm, then {sinkage} m)")
    if failures:
        print("\n".join(failures))
        print("0 passed, 1 failed")
        sys.exit(1)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
