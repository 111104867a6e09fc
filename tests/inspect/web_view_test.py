#!/usr/bin/python3
"""vtim-inspect serve, the live web view, in a real browser during a drive.

A demo database is served by vtim-server (vtim-drive drives a car on it) and, read-only
beside it, by `vtim-inspect serve`. Headless Chromium loads the page before the drive,
while the car drives, and after it; each time the page's own canvas colour is read at
a rut and away from the ruts (#probe), and its colour bar at the layer's range. Checks:
the canvas changes where the ruts are and shows the rut at the ramp's low end, the
colour bar's numbers are the range /api/layer answers for the same box, the live
update (since=VERSION) answers "unchanged" until steps are checkpointed; the HTTP API's
errors name the parameter; the page refuses non-loopback addresses and writes; the
database is not written. A screenshot is saved (--screenshot).
"""
import argparse
import base64
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request

STOPS = [(48, 18, 59), (40, 98, 210), (28, 170, 200), (60, 200, 120), (180, 220, 60), (250, 230, 40)]


def colour(t):
    """The page's ramp (serve_page.cc)."""
    t = min(1.0, max(0.0, t)) * (len(STOPS) - 1)
    i = min(len(STOPS) - 2, int(t))
    f = t - i
    return tuple(a + f * (b - a) for a, b in zip(STOPS[i], STOPS[i + 1]))


def ramp_position(rgb):
    """The t whose ramp colour is nearest rgb, and the distance."""
    best = min((sum((c - d) ** 2 for c, d in zip(colour(k / 1000), rgb)) ** 0.5, k / 1000) for k in range(1001))
    return best[1], best[0]


def get(base, path, **params):
    url = f"{base}{path}?{urllib.parse.urlencode(params)}" if params else f"{base}{path}"
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def values_of(layer):
    raw = base64.b64decode(layer["values"])
    return struct.unpack(f"<{len(raw) // 4}f", raw)


def chromium(url, extra, timeout=120):
    out = subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                          "--window-size=1200,800", "--virtual-time-budget=4000"] + extra + [url],
                         capture_output=True, text=True, timeout=timeout)
    return out


def page_state(url):
    """The page's #status (JSON), #probe lines and colour bar after it has loaded."""
    out = chromium(url, ["--dump-dom"])
    dom = out.stdout
    def text(element_id, tag="span"):
        m = re.search(rf'<{tag} id="{element_id}">([^<]*)</{tag}>', dom)
        return m.group(1) if m else None
    status = text("status", "div")
    probes = {}
    for line in (text("probe", "pre") or "").splitlines():
        m = re.match(r"(.+),(.+): (\d+),(\d+),(\d+)", line)
        if m:
            probes[(float(m.group(1)), float(m.group(2)))] = tuple(int(m.group(k)) for k in (3, 4, 5))
    return {"status": json.loads(status) if status else None, "probes": probes, "min": text("cbar-min"),
            "max": text("cbar-max"), "unit": text("cbar-unit"), "error": text("error", "div"), "dom": dom}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", required=True)
    p.add_argument("--support", required=True, help="tests/python (vtim_test_support.py)")
    p.add_argument("--screenshot", required=True)
    a = p.parse_args()
    sys.path.insert(0, a.support)
    from vtim_test_support import start_server, stop_server
    failures = []

    def check(ok, message):
        if not ok:
            failures.append(message)
        return ok

    with tempfile.TemporaryDirectory() as tmp:
        db = os.path.join(tmp, "demo.sqlite")
        subprocess.run([os.path.join(a.bin, "vtim-import"), "demo", "--db", db], check=True, capture_output=True)
        inspect = os.path.join(a.bin, "vtim-inspect")
        for bad in ("0.0.0.0:8080", "192.168.1.10:80", "127.0.0.1:70000", "nocolon"):
            out = subprocess.run([inspect, "serve", "--db", db, "--listen", bad], capture_output=True, text=True,
                                 timeout=30)
            check(out.returncode == 2 and "--listen" in out.stderr, f"--listen {bad}: {out.returncode} {out.stderr}")
        out = subprocess.run([inspect, "serve", "--db", db, "--listen", "0.0.0.0:8080"], capture_output=True, text=True)
        check("loopback" in out.stderr, f"a non-loopback address is refused without saying why: {out.stderr}")

        server, port = start_server(a.bin, db)
        web = subprocess.Popen([inspect, "serve", "--db", db, "--listen", "127.0.0.1:0"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        drive = None
        try:
            m = re.search(r"serving (http://127\.0\.0\.1:\d+/)", web.stdout.readline())
            if not m:
                sys.exit("vtim-inspect serve did not say where it serves")
            base = m.group(1)
            code, terrains = get(base, "api/terrains")
            check(code == 200 and [t["name"] for t in terrains["terrains"]] == ["demo"], f"api/terrains: {terrains}")
            demo = terrains["terrains"][0]
            check(demo["states"][0] == "current" and "pristine" in demo["states"], f"states: {demo['states']}")
            check(len(demo["layers"]) > 0 and demo["spacing"] > 0, f"layers {demo['layers']}, spacing {demo['spacing']}")
            # Errors name the parameter.
            for params, want_code, want in (
                    (dict(terrain="demo", layer="bogus"), 400, "bogus"),
                    (dict(terrain="nope", layer="dz"), 404, "nope"),
                    (dict(terrain="demo", layer="dz", bbox="-50,0,10,10"), 400, "bbox"),
                    (dict(terrain="demo", layer="dz", bbox="0,0,400,300", px="0.01"), 400, "px"),
                    (dict(terrain="demo", layer="dz", snapshot="missing"), 404, "missing"),
                    (dict(terrain="demo", layer="density", depth="99"), 400, "depth"),
                    (dict(layer="dz"), 400, "terrain")):
                code, body = get(base, "api/layer", **params)
                check(code == want_code and want in body.get("error", ""), f"api/layer {params}: {code} {body}")
            req = urllib.request.Request(base + "api/layer", data=b"x", method="POST")
            try:
                urllib.request.urlopen(req, timeout=10)
                failures.append("POST was answered")
            except urllib.error.HTTPError as e:
                check(e.code == 405, f"POST: {e.code}")

            # The box the page shows: the drive's start (84, 167 heading east) and 10 m on.
            box = (82.0, 164.0, 100.0, 170.0)
            scale = 0.04  # m per screen pixel: finer than the soil columns, so px is their spacing
            view = f"{(box[0] + box[2]) / 2},{(box[1] + box[3]) / 2},{scale}"
            bbox = ",".join(str(v) for v in box)
            code, before = get(base, "api/layer", terrain="demo", layer="dz", bbox=bbox, px=demo["spacing"])
            check(code == 200 and before["min"] == 0 and before["max"] == 0, f"dz before the drive: {before.get('min')}")
            code, unchanged = get(base, "api/layer", terrain="demo", layer="dz", bbox=bbox, px=demo["spacing"],
                                  since=before["version"])
            check(unchanged.get("unchanged") is True, f"since=the same version: {unchanged}")

            drive = subprocess.Popen([os.path.join(a.bin, "vtim-drive"), "--server", f"127.0.0.1:{port}", "--terrain",
                                      "demo", "--vehicle", "car", "--speed", "2", "--distance", "6", "--dt", "0.005",
                                      "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            # While it drives: the layer's version moves once the server has checkpointed steps.
            deadline = time.time() + 120
            during = None
            while time.time() < deadline and drive.poll() is None:
                code, layer = get(base, "api/layer", terrain="demo", layer="dz", bbox=bbox, px=demo["spacing"],
                                  since=before["version"])
                if not layer.get("unchanged") and layer.get("min", 0) < 0:
                    during = layer
                    break
                time.sleep(0.5)
            if check(during is not None, "no rut became visible while the car drove"):
                page = page_state(f"{base}#terrain=demo&layer=dz&view={view}&live=0")
                check(page["status"] is not None and page["status"]["min"] < 0,
                      f"the page during the drive shows no rut: {page['status']} {page['error']}")
            out, _ = drive.communicate(timeout=300)
            check(drive.returncode == 0, f"vtim-drive failed: {out}")
            time.sleep(2.5)  # the server checkpoints every second

            code, after = get(base, "api/layer", terrain="demo", layer="dz", px=demo["spacing"])  # the touched box
            check(code == 200 and after["min"] < -1e-4, f"the rut after the drive: {after.get('min')}")
            vals = values_of(after)
            k = min(range(len(vals)), key=lambda n: vals[n])
            rut = (after["x0"] + (k % after["nx"] + 0.5) * after["px"], after["y0"] + (k // after["nx"] + 0.5) * after["px"])
            away = (rut[0], box[3] - 0.5)  # north of the car, untouched
            check(box[0] < rut[0] < box[2] and box[1] < rut[1] < box[3], f"the deepest rut {rut} is outside {box}")
            probe = f"{rut[0]:.3f},{rut[1]:.3f};{away[0]:.3f},{away[1]:.3f}"
            url = f"{base}#terrain=demo&layer=dz&view={view}&live=0&probe={probe}"
            first = page_state(url)
            st = first["status"]
            if check(st is not None, f"the page shows no layer: {first['error']}\n{first['dom'][:2000]}"):
                check(st["layer"] == "dz" and st["unit"] == "m" and first["unit"] == "m",
                      f"layer/unit: {st} {first['unit']}")
                check(abs(st["min"] - after["min"]) <= 1e-6 and st["min"] < 0,
                      f"the page's range min {st['min']} is not the rut's {after['min']}")
                # The colour bar's numbers are the range (4 significant digits).
                for label, value in (("min", st["min"]), ("max", st["max"])):
                    shown_text = first[label]
                    check(shown_text is not None and abs(float(shown_text) - value) <= 5e-4 * max(abs(value), 1e-9),
                          f"colour bar {label} '{shown_text}' is not the layer's {value}")
                rgb_rut, rgb_away = first["probes"].get((round(rut[0], 3), round(rut[1], 3))), None
                for (x, y), rgb in first["probes"].items():
                    if abs(y - away[1]) < 1e-3:
                        rgb_away = rgb
                if check(rgb_rut is not None and rgb_away is not None, f"probes: {first['probes']}"):
                    t, dist = ramp_position(rgb_rut)
                    check(dist < 6 and t < 0.4, f"the rut's colour {rgb_rut} is not low on the ramp (t {t})")
                    span = st["max"] - st["min"]
                    want = colour((0 - st["min"]) / span)
                    check(max(abs(c - w) for c, w in zip(rgb_away, want)) <= 3,
                          f"away from the ruts the colour {rgb_away} is not the ramp's colour of 0, {want}")
            # Before the drive the same probes showed one flat colour (the ramp's middle).
            flat = colour(0.5)
            page0 = page_state(f"{base}#terrain=demo&layer=dz&view={view}&live=0&state=pristine&probe={probe}")
            for rgb in page0["probes"].values():
                check(max(abs(c - w) for c, w in zip(rgb, flat)) <= 3, f"pristine: colour {rgb}, not flat {flat}")
            check(len(page0["probes"]) == 2, f"pristine probes: {page0['probes']} {page0['error']}")
            # Compare: current minus pristine is the change itself.
            code, diff = get(base, "api/layer", terrain="demo", layer="dz", px=demo["spacing"], compare="pristine")
            check(code == 200 and abs(diff["min"] - after["min"]) < 1e-6, f"current - pristine: {diff.get('min')}")
            code, prof = get(base, "api/profile", terrain="demo", **{"from": f"{rut[0]},{box[1] + 0.5}",
                                                                    "to": f"{rut[0]},{box[3] - 0.5}"})
            check(code == 200 and min(prof["change"]) < 0.5 * after["min"], f"profile across the rut: {prof}")
            # The screenshot: zoomed onto the ruts, with the profile across both wheel tracks.
            close = f"{rut[0] + 1.5},{box[1] + 3},0.008"
            across = f"{rut[0] + 1},{box[1] + 1},{rut[0] + 1},{box[3] - 1}"
            shot = chromium(f"{base}#terrain=demo&layer=dz&view={close}&live=0&line={across}",
                            [f"--screenshot={a.screenshot}"])
            check(os.path.getsize(a.screenshot) > 10000 if os.path.exists(a.screenshot) else False,
                  f"no screenshot: {shot.stderr[-2000:]}")
            code, t2 = get(base, "api/terrains")
            check(any(s["steps"] > 0 for s in t2["terrains"][0]["sessions"]), f"sessions: {t2['terrains'][0]['sessions']}")
            stop_server(server, failures)
        finally:
            for proc in (drive, web, server):
                if proc is not None and proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        proc.kill()
        check(web.returncode == 0, f"vtim-inspect serve exited with {web.returncode} after SIGTERM")
    if failures:
        print("\n".join(failures))
        print("0 passed, 1 failed")
        sys.exit(1)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
