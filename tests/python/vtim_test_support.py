"""Helpers of the Python-driven tests: a real vtim-server on a free loopback port,
certificates made with the openssl command, and a fresh virtual environment with the
vtim package installed from clients/python (no network: Debian's python3-grpcio and
python3-protobuf come through --system-site-packages)."""
import os
import re
import signal
import subprocess
import sys
import time

DEBIAN_PYTHON = "/usr/bin/python3"


def start_server(bin_dir, db, extra=()):
    """vtim-server on a free loopback port; returns (process, port)."""
    server = subprocess.Popen([os.path.join(bin_dir, "vtim-server"), "--db", db, "--listen", "127.0.0.1:0",
                               "--backend", "cpu", "--shutdown-grace", "1"] + list(extra),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 30
    while time.time() < deadline:
        line = server.stdout.readline()
        if not line:
            break
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
        if m:
            return server, int(m.group(1))
    server.kill()
    sys.exit("the server did not say where it listens")


def stop_server(server, failures):
    server.send_signal(signal.SIGTERM)
    code = server.wait(timeout=30)
    if code != 0:
        failures.append(f"the server exited with {code} after SIGTERM")


def make_certificates(tmp):
    """A CA and a server certificate for 127.0.0.1 (EC P-256, one day): ca.pem, server.pem, server.key."""
    key = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-noenc"]
    p = lambda name: os.path.join(tmp, name)
    with open(p("server.ext"), "w") as f:
        f.write("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for command in (
            ["req", "-x509"] + key + ["-keyout", p("ca.key"), "-out", p("ca.pem"), "-days", "1", "-subj", "/CN=ca"],
            ["req"] + key + ["-keyout", p("server.key"), "-out", p("server.csr"), "-subj", "/CN=localhost"],
            ["x509", "-req", "-in", p("server.csr"), "-CA", p("ca.pem"), "-CAkey", p("ca.key"), "-CAcreateserial",
             "-out", p("server.pem"), "-days", "1", "-extfile", p("server.ext")]):
        subprocess.run(["openssl"] + command, check=True, capture_output=True)


def make_venv(tmp, package_dir):
    """A virtual environment in tmp/venv with `pip install package_dir`; returns its python.
    The package is built from a copy of the source folder, so the test leaves no
    build/ or .egg-info behind in the repository."""
    package_dir = os.path.abspath(package_dir)
    venv = os.path.join(tmp, "venv")
    subprocess.run([DEBIAN_PYTHON, "-m", "venv", "--system-site-packages", venv], check=True)
    python = os.path.join(venv, "bin", "python")
    env = dict(os.environ, VTIM_PROTO_DIR=os.path.join(package_dir, "..", "..", "proto"))
    copy = os.path.join(tmp, "clients-python")
    subprocess.run(["cp", "-r", package_dir, copy], check=True)
    out = subprocess.run([python, "-m", "pip", "install", "--no-index", "--no-build-isolation", "--quiet", copy],
                         capture_output=True, text=True, env=env, cwd=tmp)
    if out.returncode != 0:
        sys.exit(f"pip install {package_dir} failed:\n{out.stdout}\n{out.stderr}")
    return python


class TcpProxy:
    """A loopback TCP proxy to 127.0.0.1:target_port on a port of its own (.port): cut()
    closes every connection and refuses new ones, restore() listens on the same port
    again. Shows what a client does when the network fails under it."""

    def __init__(self, target_port):
        import socket
        import threading
        self._socket, self._threading = socket, threading
        self._target = target_port
        self._lock = threading.Lock()
        self._conns = []
        self.port = 0
        self._listen()

    def _listen(self):
        s = self._socket.socket()
        s.setsockopt(self._socket.SOL_SOCKET, self._socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", self.port))
        s.listen(16)
        self.port = s.getsockname()[1]
        self._listener = s
        self._threading.Thread(target=self._accept, args=(s,), daemon=True).start()

    def _accept(self, listener):
        while True:
            try:
                c, _ = listener.accept()
            except OSError:
                return  # cut
            try:
                t = self._socket.create_connection(("127.0.0.1", self._target))
            except OSError:
                c.close()
                continue
            with self._lock:
                self._conns += [c, t]
            for a, b in ((c, t), (t, c)):
                self._threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(a, b):
        try:
            while True:
                data = a.recv(65536)
                if not data:
                    break
                b.sendall(data)
        except OSError:
            pass
        for s in (a, b):
            try:
                s.shutdown(2)
            except OSError:
                pass

    def cut(self):
        with self._lock:
            try:  # wakes the accept() blocked on it; close() alone leaves the port bound
                self._listener.shutdown(self._socket.SHUT_RDWR)
            except OSError:
                pass
            self._listener.close()
            for s in self._conns:
                try:
                    s.shutdown(2)
                except OSError:
                    pass
                s.close()
            self._conns = []

    def restore(self):
        self._listen()
