#include "status_map.h"

namespace vtim {

grpc::Status ToGrpcStatus(const Status& s) {
  using C = Status::Code;
  grpc::StatusCode code = grpc::StatusCode::UNKNOWN;
  switch (s.code()) {
    case C::kOk: return grpc::Status::OK;
    case C::kInvalidArgument: code = grpc::StatusCode::INVALID_ARGUMENT; break;
    case C::kOutOfRange: code = grpc::StatusCode::OUT_OF_RANGE; break;
    case C::kNotFound: code = grpc::StatusCode::NOT_FOUND; break;
    case C::kAlreadyExists: code = grpc::StatusCode::ALREADY_EXISTS; break;
    case C::kCorruption: code = grpc::StatusCode::DATA_LOSS; break;
    case C::kIOError: code = grpc::StatusCode::UNAVAILABLE; break;
    case C::kResourceExhausted: code = grpc::StatusCode::RESOURCE_EXHAUSTED; break;
    case C::kFailedPrecondition: code = grpc::StatusCode::FAILED_PRECONDITION; break;
    case C::kUnimplemented: code = grpc::StatusCode::UNIMPLEMENTED; break;
    case C::kInternal: code = grpc::StatusCode::INTERNAL; break;
    case C::kAborted: code = grpc::StatusCode::ABORTED; break;
  }
  return grpc::Status(code, s.message());
}

std::string TileOwnerAddress(const grpc::Status& status) {
  if (status.error_code() != grpc::StatusCode::ABORTED) return "";
  const std::string& m = status.error_message();
  static const std::string kOwnedBy = "is owned by vtim-server ";
  const size_t at = m.find(kOwnedBy);
  if (at == std::string::npos) return "";
  const size_t from = at + kOwnedBy.size();
  const size_t end = m.find_first_of(" ;'\"", from);
  return m.substr(from, end == std::string::npos ? std::string::npos : end - from);
}

}  // namespace vtim
