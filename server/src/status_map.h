// The one place where a vtim::Status becomes a grpc::Status.
#pragma once

#include <grpcpp/support/status.h>

#include "vtim/base/status.h"

namespace vtim {

grpc::Status ToGrpcStatus(const Status& status);

}  // namespace vtim
