// TerrainService: the vtim.v1.Terrain gRPC service. Thin: validate and convert the
// request, call the engine, convert the result; no physics and no SQL here.
// Thread-safe (the engine is); gRPC calls it from its own threads.
#pragma once

#include <atomic>

#include "sessions.h"
#include "step_admission.h"
#include "token_auth.h"
#include "vtim/cache/engine.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {

class TerrainService final : public v1::Terrain::Service {
 public:
  // REQUIRES: max_inflight_steps >= 1.
  TerrainService(Engine* engine, SessionTable* sessions, uint32_t max_query_points, uint32_t max_inflight_steps)
      : engine_(engine), sessions_(sessions), max_query_points_(max_query_points), admission_(max_inflight_steps) {}

  // The server's tokens (null without): sessions are bound to the token that opened them.
  void SetTokens(std::shared_ptr<const TokenAuthProcessor> tokens) { tokens_ = std::move(tokens); }

  grpc::Status ListTerrains(grpc::ServerContext*, const v1::ListTerrainsRequest*, v1::ListTerrainsResponse*) override;
  grpc::Status GetTerrainInfo(grpc::ServerContext*, const v1::GetTerrainInfoRequest*, v1::TerrainInfo*) override;
  grpc::Status Query(grpc::ServerContext*, const v1::QueryRequest*, v1::QueryResponse*) override;
  grpc::Status GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::Stats*) override;
  grpc::Status OpenSession(grpc::ServerContext*, const v1::OpenSessionRequest*, v1::OpenSessionResponse*) override;
  grpc::Status CloseSession(grpc::ServerContext*, const v1::CloseSessionRequest*, v1::CloseSessionResponse*) override;
  grpc::Status StepWheels(grpc::ServerContext*, const v1::StepWheelsRequest*, v1::StepWheelsResponse*) override;
  grpc::Status StreamWheels(grpc::ServerContext*,
                            grpc::ServerReaderWriter<v1::StepWheelsResponse, v1::StepWheelsRequest>*) override;
  grpc::Status ApplyLoads(grpc::ServerContext*, const v1::ApplyLoadsRequest*, v1::ApplyLoadsResponse*) override;
  grpc::Status Checkpoint(grpc::ServerContext*, const v1::CheckpointRequest*, v1::CheckpointResponse*) override;
  grpc::Status CreateSnapshot(grpc::ServerContext*, const v1::CreateSnapshotRequest*,
                              v1::CreateSnapshotResponse*) override;
  grpc::Status ListSnapshots(grpc::ServerContext*, const v1::ListSnapshotsRequest*, v1::ListSnapshotsResponse*) override;
  grpc::Status ResetToSnapshot(grpc::ServerContext*, const v1::ResetToSnapshotRequest*,
                               v1::ResetToSnapshotResponse*) override;
  grpc::Status ReadRegion(grpc::ServerContext*, const v1::ReadRegionRequest*,
                          grpc::ServerWriter<v1::RegionTile>*) override;

  // From now on each StreamWheels stream ends before its next message, with
  // UNAVAILABLE ("the server is shutting down"): every message it applied has had its
  // response written, so a client knows exactly which steps were applied.
  void BeginShutdown() { shutting_down_.store(true, std::memory_order_release); }
  // One of several servers on a shared terrain (--shared): snapshots and resets,
  // which need every server's tiles written at one instant, are refused.
  void SetShared(bool shared) { shared_ = shared; }

  static constexpr int kMaxLoads = 100000;
  static constexpr double kMaxDt = kMaxStepDt;  // s, the engine's bound

 private:
  // StepWheels and each message of StreamWheels.
  // Which token called ("" without tokens).
  std::string Caller(grpc::ServerContext* ctx) const;
  grpc::Status Step(const std::string& caller, const v1::StepWheelsRequest& request, v1::StepWheelsResponse* response);

  // `status` with, where it refuses a step because another server owns a tile it
  // writes (ABORTED), the owner's address in the trailing metadata vtim-tile-owner.
  static grpc::Status Refused(grpc::ServerContext* ctx, grpc::Status status);
  // FAILED_PRECONDITION for snapshots and resets on a shared terrain; OK otherwise.
  grpc::Status NotShared(const char* what) const;

  // RESOURCE_EXHAUSTED when the ticket was refused.
  grpc::Status Busy() const;
  // The open session `id` (its deadline moved on); else *ended says why, and for a
  // numbered step (sequence != 0) of an ended session whether it was applied
  // (ALREADY_EXISTS) or not (NOT_FOUND), from the engine's step tags.
  StatusOr<std::shared_ptr<Session>> SteppedSession(const std::string& id, uint64_t sequence, grpc::Status* ended);

  Engine* engine_;
  std::shared_ptr<const TokenAuthProcessor> tokens_;
  SessionTable* sessions_;
  uint32_t max_query_points_;
  StepAdmission admission_;
  std::atomic<bool> shutting_down_{false};
  bool shared_ = false;
};

}  // namespace vtim
