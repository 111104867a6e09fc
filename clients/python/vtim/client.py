"""A typed wrapper over the vtim.v1 gRPC stubs: the same operations as the C++
libvtim_client (connect, list terrains, batched queries, sessions with wheels and tires,
unary and streamed steps, surface loads, regions, close).

Arrays: where numpy is importable, per-point and per-wheel results are numpy arrays and
inputs may be arrays (an (n, 13) array of wheel states, an (n, k) array of loads);
without numpy they are lists. Every failed call raises VtimError with the gRPC code
and the server's message. Units are SI, world frame (x east, y north, z up).

Thread safety: a Client may be shared by threads (gRPC channels are); a Session
belongs to one simulation loop.
"""
from __future__ import annotations

import dataclasses
import enum
import queue
import time
from typing import Any, Iterable, List, Optional, Sequence, Tuple, Union

import grpc

from .v1 import terrain_pb2 as pb
from .v1 import terrain_pb2_grpc

try:
    import numpy as np
except ImportError:  # the wrapper works on lists without numpy
    np = None

MAX_RECEIVE_BYTES = 64 << 20  # a ReadRegion tile or a 100,000-point Query fits


class VtimError(Exception):
    """A failed call: `call` ("Query"), `code` (the gRPC code's name, "OUT_OF_RANGE"),
    `details` (the server's message, which names the field and its bound)."""

    def __init__(self, call: str, code: str, details: str, owner: str = ""):
        super().__init__(f"{call}: {code}: {details}")
        self.call, self.code, self.details = call, code, details
        # ABORTED because another server owns ground the step writes: its HOST:PORT
        # (trailing metadata vtim-tile-owner), else "".
        self.owner = owner


TILE_OWNER_METADATA = "vtim-tile-owner"


def _owner(e) -> str:
    """The owner an ABORTED step names (several servers on one terrain), or ""."""
    try:
        if e.code() != grpc.StatusCode.ABORTED:
            return ""
        for key, value in e.trailing_metadata() or ():
            if key == TILE_OWNER_METADATA:
                return value
    except Exception:  # an error raised before any call was made has no metadata
        pass
    return ""


def _invoke(call: str, fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except grpc.RpcError as e:
        raise VtimError(call, e.code().name, e.details()) from None


class Query(enum.IntFlag):
    """Fields of Client.query (0: all)."""
    ALL = 0
    HEIGHT = 1
    UNDISTURBED_HEIGHT = 2
    HEIGHT_CHANGE = 4
    NORMAL = 8
    RCI = 16
    USCS = 32


class Region(enum.IntFlag):
    """Fields of Client.read_region (0: all)."""
    ALL = 0
    HEIGHT_CHANGE = 1
    BERM = 2
    ENERGY = 4
    DENSITY = 8


@dataclasses.dataclass
class Tire:
    """A tire: a preset ("paper", "passenger-car"), non-zero fields overriding it; or
    preset "" and every field (docs/API.md, "TireSpec and presets")."""
    preset: str = "paper"
    radius: float = 0.0                      # m
    width: float = 0.0                       # m
    rings: int = 0                           # elements across the width
    elements: int = 0                        # around each ring
    radial_stiffness: float = 0.0            # N/m per element
    interradial_stiffness: float = 0.0       # N/m
    radial_damping: float = 0.0              # N s/m
    tread_tangential_stiffness: float = 0.0  # N/m per element (0: no tread masses)
    tread_lateral_stiffness: float = 0.0     # N/m per element


@dataclasses.dataclass
class Wheel:
    tire: Tire = dataclasses.field(default_factory=Tire)
    name: str = ""


WHEEL_STATE_COLUMNS = ("x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz")


@dataclasses.dataclass
class WheelState:
    """A wheel for one step: centre (m), orientation wheel -> world (unit quaternion; the
    wheel frame has x forward, y along the axle, z up), velocity (m/s), angular velocity
    (rad/s, world frame). As an array row: WHEEL_STATE_COLUMNS."""
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    qw: float = 1.0
    qx: float = 0.0
    qy: float = 0.0
    qz: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    wx: float = 0.0
    wy: float = 0.0
    wz: float = 0.0


# The columns of a load array, in this order (an array may stop after any column: an
# (n, 4) array gives x, y, fz and area). Note: area comes before fx, unlike the proto.
SURFACE_LOAD_COLUMNS = ("x", "y", "fz", "area", "fx", "fy", "shear_x", "shear_y", "slip_x", "slip_y",
                        "bulldoze_x", "bulldoze_y")


@dataclasses.dataclass
class SurfaceLoad:
    """A surface load (docs/MODEL.md): position (m), fz (N, >= 0, down), area (m^2,
    (0, 1]), tangential force on the soil (N), the contact's Janosi shear displacement,
    its slip this step and its sideways motion in its rut this step (m)."""
    x: float = 0.0
    y: float = 0.0
    fz: float = 0.0
    area: float = 0.0
    fx: float = 0.0
    fy: float = 0.0
    shear_x: float = 0.0
    shear_y: float = 0.0
    slip_x: float = 0.0
    slip_y: float = 0.0
    bulldoze_x: float = 0.0
    bulldoze_y: float = 0.0


Array = Any  # a numpy array where numpy is installed, else a list


def _array(values: Iterable[float], dtype: str = "float64") -> Array:
    return np.asarray(list(values), dtype=dtype) if np is not None else list(values)


def _rows(values, columns: Sequence[str], kind) -> List[dict]:
    """Dataclass objects, or rows of an array-like, as dicts of the message's fields."""
    out = []
    for i, v in enumerate(values):
        if isinstance(v, kind):
            out.append(dataclasses.asdict(v))
            continue
        row = [float(c) for c in v]
        if len(row) > len(columns):
            raise ValueError(f"row {i} has {len(row)} columns; at most {len(columns)} ({', '.join(columns)})")
        out.append(dict(zip(columns, row)))
    return out


@dataclasses.dataclass
class QueryResult:
    """One entry per point for every field asked for; the others are empty."""
    height: Array                # m, deformed
    undisturbed_height: Array    # m
    height_change: Array         # m, negative in a rut
    normal: Array                # (n, 3) unit upward normals (a list of triples without numpy)
    rci: Array                   # Rating Cone Index
    uscs: List[str]              # "CL", "SM", ...


@dataclasses.dataclass
class StepResult:
    step: int                    # the server's order of soil steps
    sequence: int                # the request's sequence, echoed
    force: Array                 # (wheels, 3) spindle force on each wheel, world frame, N
    moment: Array                # (wheels, 3) about each wheel centre, N m
    sinkage: Array               # m, deepest rut under each wheel's contacts
    contact_area: Array          # m^2
    slip_velocity: Array         # m/s
    wheel_energy: Array          # J spent on the soil this step, per wheel
    contacts: Array              # tire elements in contact, per wheel
    energy: float                # J, all wheels
    power: float                 # W


@dataclasses.dataclass
class LoadsResult:
    step: int
    sequence: int                # the request's sequence, echoed
    sinkage: Array               # m per load: rut depth of the column under it after the step
    vertical_energy: Array       # J per load (compaction)
    horizontal_energy: Array     # J per load (shear and bulldozing)
    shear_force: Array           # N per load: Janosi shear resistance tau A
    bulldozing_force: Array      # N per load
    total_vertical_energy: float
    total_horizontal_energy: float
    power: float                 # W
    compacted_volume: float      # m^3
    bulldozed_volume: float      # m^3
    max_sinkage: float           # m
    max_stress: float            # Pa


@dataclasses.dataclass
class RegionTile:
    """One soil tile's columns inside the box: column (i, j) is centred at
    (x0 + i spacing, y0 + j spacing). With numpy the fields are arrays of shape
    (columns_y, columns_x), density (columns_y, columns_x, layers); flat lists without."""
    tx: int
    ty: int
    x0: float
    y0: float
    spacing: float
    columns_x: int
    columns_y: int
    layers: int
    height_change: Array
    berm: Array
    energy: Array
    density: Array


def _grid(values, shape) -> Array:
    if np is None:
        return list(values)
    a = np.asarray(values, dtype="float32")
    return a.reshape(shape) if a.size else a


def _triples(a, b, c) -> Array:
    if np is not None:
        return np.column_stack([_array(a), _array(b), _array(c)]) if len(a) else np.zeros((0, 3))
    return [(x, y, z) for x, y, z in zip(a, b, c)]


def _read(what: str, path: Optional[str], binary: bool) -> Optional[Union[str, bytes]]:
    if path is None:
        return None
    try:
        with open(path, "rb" if binary else "r") as f:
            data = f.read() if binary else f.readline().strip()
    except OSError as e:
        raise ValueError(f"{what} {path}: {e.strerror}") from None
    if not data:
        raise ValueError(f"{what} {path}: the file is empty")
    return data


class Client:
    """One channel to a vtim server. Use connect()."""

    def __init__(self, channel: grpc.Channel, timeout: float, step_retries: int = 3, retry_backoff: float = 0.1,
                 address: str = "", options: Optional[dict] = None, follow_owner: int = 3):
        self._channel = channel
        self.address = address                              # HOST:PORT
        self._options = options or {}                       # connect()'s, to reach another server
        self.follow_owner = follow_owner                    # moves of a session for one step at most
        self.stub = terrain_pb2_grpc.TerrainStub(channel)  # the raw stub, for calls the wrapper lacks
        self.timeout = timeout                              # s per unary call
        self.step_retries = step_retries                    # tries again of a step that failed UNAVAILABLE
        self.retry_backoff = retry_backoff                  # s before the first of them, doubling

    def _wait_before_retry(self, attempt: int) -> None:
        """Sleeps retry_backoff * 2**(attempt - 1), then waits (at most `timeout`) for
        the channel to connect again."""
        time.sleep(self.retry_backoff * (1 << (attempt - 1)))
        try:
            grpc.channel_ready_future(self._channel).result(timeout=self.timeout)
        except grpc.FutureTimeoutError:
            pass  # the retry fails and says why

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._channel.close()

    def list_terrains(self) -> List[pb.TerrainInfo]:
        return list(_invoke("ListTerrains", self.stub.ListTerrains, pb.ListTerrainsRequest(),
                            timeout=self.timeout).terrains)

    def terrain_info(self, terrain: str) -> pb.TerrainInfo:
        return _invoke("GetTerrainInfo", self.stub.GetTerrainInfo, pb.GetTerrainInfoRequest(terrain=terrain),
                       timeout=self.timeout)

    def query(self, terrain: str, x: Iterable[float], y: Iterable[float], fields: int = Query.ALL) -> QueryResult:
        """One batch of points (x and y of the same length)."""
        r = _invoke("Query", self.stub.Query, pb.QueryRequest(terrain=terrain, x=[float(v) for v in x],
                                                             y=[float(v) for v in y], fields=int(fields)),
                    timeout=self.timeout)
        uscs = ["" if c == pb.USCS_UNSPECIFIED else pb.UscsClass.Name(c)[5:] for c in r.uscs]
        return QueryResult(_array(r.height), _array(r.undisturbed_height), _array(r.height_change),
                           _triples(r.normal_x, r.normal_y, r.normal_z), _array(r.rci), uscs)

    def stats(self) -> pb.Stats:
        return _invoke("GetStats", self.stub.GetStats, pb.GetStatsRequest(), timeout=self.timeout)

    def read_region(self, terrain: str, box: Tuple[float, float, float, float],
                    fields: int = Region.ALL) -> List[RegionTile]:
        """The soil state in box = (min_x, min_y, max_x, max_y), one tile per soil tile with state."""
        min_x, min_y, max_x, max_y = (float(v) for v in box)
        req = pb.ReadRegionRequest(terrain=terrain, fields=int(fields),
                                   box=pb.Extent(min_x=min_x, min_y=min_y, max_x=max_x, max_y=max_y))
        tiles = _invoke("ReadRegion", lambda: list(self.stub.ReadRegion(req, timeout=self.timeout)))
        out = []
        for t in tiles:
            cols = (t.columns_y, t.columns_x)
            out.append(RegionTile(t.tx, t.ty, t.x0, t.y0, t.spacing, t.columns_x, t.columns_y, t.layers,
                                  _grid(t.height_change, cols), _grid(t.berm, cols), _grid(t.energy, cols),
                                  _grid(t.density, cols + (t.layers,))))
        return out

    def checkpoint(self) -> int:
        """Returns when every step acknowledged before is durable; its step number."""
        return _invoke("Checkpoint", self.stub.Checkpoint, pb.CheckpointRequest(), timeout=self.timeout).step

    def create_snapshot(self, terrain: str, name: str) -> None:
        """Names the soil state after every step acknowledged before (docs/API.md, "Snapshots")."""
        _invoke("CreateSnapshot", self.stub.CreateSnapshot, pb.CreateSnapshotRequest(terrain=terrain, name=name),
                timeout=self.timeout)

    def list_snapshots(self, terrain: str) -> List[pb.Snapshot]:
        return list(_invoke("ListSnapshots", self.stub.ListSnapshots, pb.ListSnapshotsRequest(terrain=terrain),
                            timeout=self.timeout).snapshots)

    def reset_to_snapshot(self, terrain: str, name: str) -> None:
        """Makes a snapshot's state ("pristine": as imported) the present one for every client."""
        _invoke("ResetToSnapshot", self.stub.ResetToSnapshot, pb.ResetToSnapshotRequest(terrain=terrain, name=name),
                timeout=self.timeout)

    def open_session(self, terrain: str, wheels: Sequence[Union[Wheel, Tire]] = (), name: str = "",
                     idle_timeout_s: float = 0.0) -> "Session":
        """A vehicle on `terrain`: its wheels (Wheel, or a Tire for an unnamed wheel), or
        none for a session that only applies loads."""
        specs = []
        for w in wheels:
            w = w if isinstance(w, Wheel) else Wheel(tire=w)
            specs.append(pb.WheelSpec(name=w.name, tire=pb.TireSpec(**dataclasses.asdict(w.tire))))
        r = _invoke("OpenSession", self.stub.OpenSession,
                    pb.OpenSessionRequest(name=name, terrain=terrain, wheels=specs, idle_timeout_s=idle_timeout_s),
                    timeout=self.timeout)
        return Session(self, r.session, list(r.elements),
                       pb.OpenSessionRequest(name=name, terrain=terrain, wheels=specs, idle_timeout_s=idle_timeout_s))


class _Stream:
    """One StreamWheels call: one request in, one response out, in order."""

    def __init__(self, stub):
        self._requests: "queue.Queue" = queue.Queue()
        self._responses = stub.StreamWheels(iter(self._requests.get, None))

    def step(self, request: pb.StepWheelsRequest) -> pb.StepWheelsResponse:
        self._requests.put(request)
        try:
            return next(self._responses)
        except StopIteration:
            raise VtimError("StreamWheels", "UNAVAILABLE", "the server ended the stream") from None
        except grpc.RpcError as e:
            raise VtimError("StreamWheels", e.code().name, e.details(), _owner(e)) from None

    def close(self) -> None:
        self._requests.put(None)
        try:
            for _ in self._responses:
                pass
        except grpc.RpcError as e:
            raise VtimError("StreamWheels", e.code().name, e.details()) from None


class Session:
    """One vehicle's wheels on one terrain. Use Client.open_session; closes on `with` exit."""

    def __init__(self, client: Client, session_id: str, elements: List[int],
                 open_request: Optional[pb.OpenSessionRequest] = None):
        self._client = client
        self._open_request = open_request  # to open it again on the owner of its ground
        self.moves = 0  # how often steps moved it to another server
        self.id = session_id
        self.elements = elements  # tire elements per wheel
        self._stream: Optional[_Stream] = None
        self._closed = False
        self.last_sequence = 0  # the last step's number (answered, or being sent)
        self._previous = 0

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        if not self._closed:
            self.close()

    def _request(self, dt: float, wheels, sequence: Optional[int]) -> pb.StepWheelsRequest:
        if self._closed:
            raise VtimError("StepWheels", "FAILED_PRECONDITION", "the session is closed")
        states = [pb.WheelState(**r) for r in _rows(wheels, WHEEL_STATE_COLUMNS, WheelState)]
        return pb.StepWheelsRequest(session=self.id, dt=float(dt), wheels=states, sequence=self._number(sequence))

    def _number(self, sequence: Optional[int]) -> int:
        self._previous = self.last_sequence
        self.last_sequence = self.last_sequence + 1 if sequence is None else int(sequence)
        return self.last_sequence

    def _unnumber(self) -> None:
        """A step that failed took no number: the next step is sent with it (the server
        wants no gap, and answers a number it had applied from its record)."""
        self.last_sequence = self._previous

    @staticmethod
    def _result(r: pb.StepWheelsResponse) -> StepResult:
        w = r.wheels
        return StepResult(r.step, r.sequence, _triples([o.fx for o in w], [o.fy for o in w], [o.fz for o in w]),
                          _triples([o.mx for o in w], [o.my for o in w], [o.mz for o in w]),
                          _array(o.sinkage for o in w), _array(o.contact_area for o in w),
                          _array(o.slip_velocity for o in w), _array(o.energy for o in w),
                          _array((o.contacts for o in w), "int64"), r.energy, r.power)

    def step(self, dt: float, wheels, sequence: Optional[int] = None) -> StepResult:
        """One step (unary): `wheels` one WheelState per wheel, in the session's order, or
        an (n, 13) array (WHEEL_STATE_COLUMNS); dt in (0, 1] s. `sequence` is the step's
        number in the session, echoed back; not given, one more than the last sent
        (1, 2, 3, ...). A step that fails UNAVAILABLE is sent again with the same number
        (connect(step_retries=...))."""
        req = self._request(dt, wheels, sequence)
        return self._result(self._unary("StepWheels", lambda stub: stub.StepWheels, req))

    @property
    def address(self) -> str:
        """The server the session is on now: its client's, or the owner of the ground a
        step moved it to."""
        return self._client.address

    def _move_to(self, owner: str) -> None:
        """A session with the same options on `owner` replaces this one, which is closed
        (its steps stay in the soil). The tires start with fresh element memory there."""
        there = connect(owner, **self._client._options)
        r = _invoke("OpenSession", there.stub.OpenSession, self._open_request, timeout=there.timeout)
        stream, self._stream = self._stream, None
        try:
            if stream is not None:
                stream.close()
            self._client.stub.CloseSession(pb.CloseSessionRequest(session=self.id), timeout=self._client.timeout)
        except (grpc.RpcError, VtimError):
            pass  # the old session ends by itself; nothing of it is lost
        self._client, self.id, self.elements = there, r.session, list(r.elements)
        self.moves += 1

    def _follows(self, owner: str, moves: int) -> bool:
        return bool(owner) and self._open_request is not None and moves < self._client.follow_owner

    def _unary(self, call: str, fn_of, req):
        """fn_of(stub)(req), sent again with the same number after UNAVAILABLE, and to the
        owner of the ground (same number, a session there) after ABORTED naming it."""
        attempt = moves = 0
        while True:
            try:
                return fn_of(self._client.stub)(req, timeout=self._client.timeout)
            except grpc.RpcError as e:
                owner = _owner(e)
                if self._follows(owner, moves):
                    moves += 1
                    try:
                        self._move_to(owner)
                    except VtimError:
                        self._unnumber()
                        raise
                    req.session = self.id
                    continue
                if e.code() != grpc.StatusCode.UNAVAILABLE or attempt == self._client.step_retries:
                    self._unnumber()
                    raise VtimError(call, e.code().name, e.details(), owner) from None
            attempt += 1
            self._client._wait_before_retry(attempt)

    def stream_step(self, dt: float, wheels, sequence: Optional[int] = None) -> StepResult:
        """The same on the session's stream (opened by the first call), for 1 kHz loops; a
        stream that fails UNAVAILABLE is ended and the step sent again on a new one."""
        req = self._request(dt, wheels, sequence)
        attempt = moves = 0
        while True:
            if self._stream is None:
                self._stream = _Stream(self._client.stub)
            try:
                return self._result(self._stream.step(req))
            except VtimError as e:
                self._stream = None
                if self._follows(e.owner, moves):
                    moves += 1
                    try:
                        self._move_to(e.owner)
                    except VtimError:
                        self._unnumber()
                        raise
                    req.session = self.id
                    continue
                if e.code != "UNAVAILABLE" or attempt == self._client.step_retries:
                    self._unnumber()
                    raise
            attempt += 1
            self._client._wait_before_retry(attempt)

    def apply_loads(self, dt: float, loads, sequence: Optional[int] = None) -> LoadsResult:
        """The soil's answer to the simulator's own contact patch: `loads` SurfaceLoad
        objects or an (n, k) array (SURFACE_LOAD_COLUMNS, the first k); numbered and
        retried as step()."""
        if self._closed:
            raise VtimError("ApplyLoads", "FAILED_PRECONDITION", "the session is closed")
        msgs = [pb.SurfaceLoad(**r) for r in _rows(loads, SURFACE_LOAD_COLUMNS, SurfaceLoad)]
        req = pb.ApplyLoadsRequest(session=self.id, dt=float(dt), loads=msgs, sequence=self._number(sequence))
        r = self._unary("ApplyLoads", lambda stub: stub.ApplyLoads, req)
        lo = r.loads
        return LoadsResult(r.step, r.sequence, _array(o.sinkage for o in lo), _array(o.vertical_energy for o in lo),
                           _array(o.horizontal_energy for o in lo), _array(o.shear_force for o in lo),
                           _array(o.bulldozing_force for o in lo), r.vertical_energy, r.horizontal_energy, r.power,
                           r.compacted_volume, r.bulldozed_volume, r.max_sinkage, r.max_stress)

    def close(self) -> None:
        """Ends the stream (if any) and closes the session."""
        if self._closed:
            raise VtimError("CloseSession", "FAILED_PRECONDITION", "the session is closed")
        self._closed = True
        stream, self._stream = self._stream, None
        try:
            if stream is not None:
                stream.close()
        finally:
            _invoke("CloseSession", self._client.stub.CloseSession, pb.CloseSessionRequest(session=self.id),
                    timeout=self._client.timeout)


def connect(address: str, *, ca_file: Optional[str] = None, ca_pem: Optional[bytes] = None,
            token: Optional[str] = None, token_file: Optional[str] = None,
            client_cert_file: Optional[str] = None, client_key_file: Optional[str] = None,
            timeout: float = 30.0, connect_timeout: float = 10.0, step_retries: int = 3,
            retry_backoff: float = 0.1, follow_owner: int = 3) -> Client:
    """Connects to HOST:PORT: plaintext, or TLS with the CA (ca_file or ca_pem) and a
    bearer token (token, or the first line of token_file; sent over TLS only).
    step_retries: how often a step that failed UNAVAILABLE is sent again (same
    sequence), waiting retry_backoff s, then twice that, ... and for the connection.
    follow_owner: several servers on one PostgreSQL terrain: a step refused ABORTED
    because another server owns ground it writes goes to that server (a session
    there with the same options, the same sequence number), at most this many moves
    a step; 0 raises the VtimError (its .owner names the server).
    Raises ValueError for an unreadable file (named) or a token without TLS, and
    VtimError("Connect", "UNAVAILABLE", ...) when the server cannot be reached."""
    ca = ca_pem if ca_pem is not None else _read("ca_file", ca_file, True)
    token = token if token is not None else _read("token_file", token_file, False)
    cert = _read("client_cert_file", client_cert_file, True)
    key = _read("client_key_file", client_key_file, True)
    if token and ca is None:
        raise ValueError("a token needs TLS (ca_file or ca_pem): tokens are never sent in plaintext")
    if not 0 <= step_retries <= 100 or not 0 <= retry_backoff <= 60:
        raise ValueError("step_retries must be in [0, 100] and retry_backoff in [0, 60] s")
    if not 0 <= follow_owner <= 100:
        raise ValueError("follow_owner must be in [0, 100]")
    kept = dict(ca_pem=ca, token=token, client_cert_file=client_cert_file, client_key_file=client_key_file,
                timeout=timeout, connect_timeout=connect_timeout, step_retries=step_retries,
                retry_backoff=retry_backoff, follow_owner=follow_owner)
    # A server that comes back is found within a second (gRPC's default waits up to 2 min).
    options = [("grpc.max_receive_message_length", MAX_RECEIVE_BYTES),
               ("grpc.initial_reconnect_backoff_ms", 100), ("grpc.min_reconnect_backoff_ms", 100),
               ("grpc.max_reconnect_backoff_ms", 1000)]
    if ca is not None:
        credentials = grpc.ssl_channel_credentials(root_certificates=ca, private_key=key, certificate_chain=cert)
        if token:
            credentials = grpc.composite_channel_credentials(credentials, grpc.access_token_call_credentials(token))
        channel = grpc.secure_channel(address, credentials, options=options)
    else:
        channel = grpc.insecure_channel(address, options=options)
    try:
        grpc.channel_ready_future(channel).result(timeout=connect_timeout)
    except grpc.FutureTimeoutError:
        channel.close()
        raise VtimError("Connect", "UNAVAILABLE", f"cannot reach vtim-server at {address} within {connect_timeout:g} s; "
                        f"is it running there, and does it serve {'TLS' if ca is not None else 'plaintext'}?") from None
    return Client(channel, timeout, step_retries, retry_backoff, address, kept, follow_owner)
