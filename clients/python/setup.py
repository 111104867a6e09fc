"""Builds the vtim package with its gRPC stubs: protoc and grpc_python_plugin (Debian's
protobuf-compiler and protobuf-compiler-grpc) generate vtim/v1/terrain_pb2.py and
terrain_pb2_grpc.py from proto/vtim/v1/terrain.proto into the built package.

The .proto is found at ../../proto (this folder inside the vtim repository) or in the
folder named by VTIM_PROTO_DIR. Everything else is in pyproject.toml.
"""
import os
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))


class BuildWithStubs(build_py):
    def run(self):
        super().run()
        proto_dir = os.environ.get("VTIM_PROTO_DIR", os.path.join(HERE, "..", "..", "proto"))
        proto = os.path.join(proto_dir, "vtim", "v1", "terrain.proto")
        if not os.path.isfile(proto):
            raise SystemExit(f"vtim-client: {proto} not found (build from the vtim repository, or set VTIM_PROTO_DIR)")
        protoc = shutil.which("protoc")
        plugin = shutil.which("grpc_python_plugin")
        if not protoc or not plugin:
            raise SystemExit("vtim-client: protoc and grpc_python_plugin are needed "
                             "(apt-get install protobuf-compiler protobuf-compiler-grpc)")
        out = self.build_lib
        subprocess.run([protoc, "-I", proto_dir, f"--python_out={out}", f"--grpc_out={out}",
                        f"--plugin=protoc-gen-grpc={plugin}", proto], check=True)


setup(cmdclass={"build_py": BuildWithStubs})
