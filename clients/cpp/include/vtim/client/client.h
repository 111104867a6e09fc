// libvtim_client: a simulator's side of a vtim server (docs/API.md, "C++:
// libvtim_client"). A Client is one channel to the server (plaintext on loopback, or TLS
// with a CA and a bearer token); a Session is one vehicle's wheels on one terrain,
// stepped by unary calls or on one stream, or given surface loads (ApplyLoads) by a
// simulator that computes its own tire.
//
// Every call returns a vtim::Status: OK, or the gRPC code and the server's message as
// "Call: GRPC_CODE: message" (the code mapped to the nearest Status code: INVALID_ARGUMENT
// to kInvalidArgument, NOT_FOUND to kNotFound, ...; UNAVAILABLE, DEADLINE_EXCEEDED,
// UNAUTHENTICATED and the other transport failures to kIOError). Nothing throws.
//
// Thread safety: a Client may be used from several threads at once (gRPC channels
// are); a Session belongs to one simulation loop. A Session keeps its Client's channel
// alive, so either may be destroyed first.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/client/types.h"

#if defined(VTIM_CLIENT_BUILDING)
#define VTIM_CLIENT_API __attribute__((visibility("default")))
#else
#define VTIM_CLIENT_API
#endif

namespace vtim::client {

struct ConnectOptions {
  // Seconds to wait for the channel in Connect; a refused connection fails at once.
  double connect_timeout_s = 10;
  // Seconds every unary call may take (a step of a heavy vehicle on the CPU backend
  // takes milliseconds; ReadRegion of a large box can take seconds).
  double call_timeout_s = 30;
  // A step (Step, StreamStep) that fails with UNAVAILABLE (the connection dropped, the
  // server restarting) is sent again, with the same sequence number, up to this many
  // times, waiting retry_backoff_s, then twice that, ... between tries. With
  // exactly-once steps on the server, a retried step that had been applied is
  // answered from its record instead of being applied twice (docs/API.md).
  int step_retries = 3;
  double retry_backoff_s = 0.1;
  // Several servers on one PostgreSQL terrain (docs/ARCHITECTURE.md, "Several
  // servers, one terrain"): a step refused with ABORTED because another server owns
  // ground it writes names that server (trailing metadata vtim-tile-owner). The
  // Session then connects there with these options, opens a session with the same
  // SessionOptions, closes the old one, and sends the step there with the same
  // sequence number (a refused step applied nothing, and a session's first number
  // may be any). At most this many moves for one step; 0: the ABORTED is returned.
  // The new session's tires start with fresh element memory (it stays on the server
  // that held the old session).
  int follow_owner = 3;
  // TLS: the CA certificates that signed the server's certificate, as PEM text or a
  // file that Connect reads. Neither: plaintext (loopback).
  std::string ca_pem;
  std::string ca_file;
  // Sent as "authorization: Bearer TOKEN" with every call; TLS only. token_file: a
  // file whose first line is the token (not visible in ps, unlike a command line).
  std::string token;
  std::string token_file;
  // Mutual TLS, where the server asks for a client certificate (PEM text or files).
  std::string client_cert_pem, client_key_pem;
  std::string client_cert_file, client_key_file;
};

class Session;

class VTIM_CLIENT_API Client {
 public:
  // Connects to HOST:PORT. Errors: InvalidArgument (an unreadable file, named; a token
  // without TLS), IOError "cannot reach vtim-server at ADDRESS (UNAVAILABLE: ...)".
  static StatusOr<std::unique_ptr<Client>> Connect(const std::string& address, const ConnectOptions& options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  StatusOr<std::vector<TerrainInfo>> ListTerrains();
  StatusOr<TerrainInfo> GetTerrainInfo(const std::string& terrain);
  // One batch of points (x and y of the same length, at most the server's limit).
  // `fields`: QueryField bits, 0 for all.
  Status Query(const std::string& terrain, const std::vector<double>& x, const std::vector<double>& y,
               uint32_t fields, QueryResult* result);
  StatusOr<Stats> GetStats();
  // The soil state in `box`, one RegionTile per soil tile that has state.
  StatusOr<std::vector<RegionTile>> ReadRegion(const std::string& terrain, const Extent& box,
                                               uint32_t fields = kRegionAll);
  // Returns when every step acknowledged before it is in the database; the step number.
  StatusOr<uint64_t> Checkpoint();
  // Snapshots of a terrain's soil state (docs/API.md, "Snapshots"); "pristine" is the
  // terrain as imported.
  Status CreateSnapshot(const std::string& terrain, const std::string& name);
  StatusOr<std::vector<Snapshot>> ListSnapshots(const std::string& terrain);
  Status ResetToSnapshot(const std::string& terrain, const std::string& name);

  StatusOr<std::unique_ptr<Session>> OpenSession(const SessionOptions& options);

  struct Channel;  // the gRPC channel and stub (internal)

 private:
  explicit Client(std::shared_ptr<Channel> channel);
  std::shared_ptr<Channel> channel_;
};

class VTIM_CLIENT_API Session {
 public:
  // Ends the stream (if any) and closes the session when Close was not called; a
  // failure there is dropped (call Close to see it).
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const std::string& id() const { return id_; }
  // The server the session is on now (HOST:PORT): the Client's, or the owner of the
  // ground a step moved it to (ConnectOptions::follow_owner).
  const std::string& address() const;
  // How often steps moved the session to another server.
  int moves() const { return moves_; }
  size_t wheel_count() const { return elements_.size(); }
  // Tire elements per wheel.
  const std::vector<uint32_t>& elements() const { return elements_; }

  // One step of the session's wheels: `wheels` has one state per wheel, in the order
  // of SessionOptions::wheels; dt in (0, 1] s. `sequence` is the step's number in this
  // session, echoed in result->sequence (docs/API.md, "Steps applied exactly once"):
  // not given, the session numbers its steps 1, 2, 3, ... (Step, StreamStep and
  // ApplyLoads share the numbers). A step that fails with UNAVAILABLE is retried with
  // the same number (ConnectOptions::step_retries); a step that failed took no number,
  // so the next step is sent with it (where a step lost to UNAVAILABLE was applied
  // after all, the server refuses that next step with FAILED_PRECONDITION naming the
  // number to pass instead). `result` is overwritten; its vectors keep
  // their capacity from step to step.
  Status Step(double dt, const std::vector<WheelState>& wheels, StepResult* result,
              std::optional<uint64_t> sequence = std::nullopt);
  // The same on the session's StreamWheels stream (opened by the first call; one
  // request and one response per step, in order), for simulators at 1 kHz. A failed
  // stream is ended; the next StreamStep opens a new one.
  Status StreamStep(double dt, const std::vector<WheelState>& wheels, StepResult* result,
                    std::optional<uint64_t> sequence = std::nullopt);
  // The soil's response to the simulator's own contact patch (docs/API.md, "ApplyLoads"),
  // numbered and retried as Step.
  Status ApplyLoads(double dt, const std::vector<SurfaceLoad>& loads, LoadsResult* result,
                    std::optional<uint64_t> sequence = std::nullopt);
  // Ends the stream and closes the session; the first failure is returned. Further
  // calls on the session fail with FailedPrecondition.
  Status Close();

 private:
  friend class Client;
  struct Stream;
  Session(std::shared_ptr<Client::Channel> channel, std::string id, std::vector<uint32_t> elements,
          SessionOptions options);
  // A refused step named `owner`: a session there (same options) replaces this one.
  Status MoveTo(const std::string& owner);
  Status EndStream();
  uint64_t NextSequence(std::optional<uint64_t> sequence);
  Status Numbered(uint64_t previous, Status s);
  Status StreamOnce(const void* request, StepResult* result);

  std::shared_ptr<Client::Channel> channel_;
  std::string id_;
  std::vector<uint32_t> elements_;
  std::unique_ptr<Stream> stream_;
  bool closed_ = false;
  uint64_t last_sequence_ = 0;  // the last step's number (sent and answered, or being sent)
  SessionOptions options_;      // to open the session again on another server
  std::string stream_owner_;    // the owner the stream's ABORTED named (EndStream)
  int moves_ = 0;
};

}  // namespace vtim::client
