#include "channel.h"

namespace vtim::client {

const char* GrpcCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

std::string TileOwner(const grpc::ClientContext& ctx, const grpc::Status& status) {
  if (status.error_code() != grpc::StatusCode::ABORTED) return "";
  const auto& trailing = ctx.GetServerTrailingMetadata();
  auto it = trailing.find("vtim-tile-owner");
  return it == trailing.end() ? "" : std::string(it->second.data(), it->second.size());
}

Status FromGrpc(const char* call, const grpc::Status& status) {
  if (status.ok()) return Status::Ok();
  std::string m = std::string(call) + ": " + GrpcCodeName(status.error_code()) + ": " + status.error_message();
  switch (status.error_code()) {
    case grpc::StatusCode::INVALID_ARGUMENT: return Status::InvalidArgument(std::move(m));
    case grpc::StatusCode::OUT_OF_RANGE: return Status::OutOfRange(std::move(m));
    case grpc::StatusCode::NOT_FOUND: return Status::NotFound(std::move(m));
    case grpc::StatusCode::ALREADY_EXISTS: return Status::AlreadyExists(std::move(m));
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return Status::ResourceExhausted(std::move(m));
    case grpc::StatusCode::FAILED_PRECONDITION: return Status::FailedPrecondition(std::move(m));
    case grpc::StatusCode::UNIMPLEMENTED: return Status::Unimplemented(std::move(m));
    case grpc::StatusCode::INTERNAL: return Status::Internal(std::move(m));
    case grpc::StatusCode::DATA_LOSS: return Status::Corruption(std::move(m));
    case grpc::StatusCode::ABORTED: return Status::Aborted(std::move(m));
    default: return Status::IOError(std::move(m));  // UNAVAILABLE, DEADLINE_EXCEEDED, UNAUTHENTICATED, ...
  }
}

}  // namespace vtim::client
