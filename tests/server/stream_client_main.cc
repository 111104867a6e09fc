// vtim_test_stream_client: a simulator as a process of its own, for the test that
// kills a client in the middle of its stream (client_fault_test.cc). It opens a
// session with one coarse wheel, prints "session ID", then sends RollingStep k
// (x = X + 0.01 k) on one StreamWheels stream for ever, printing "step N" after each
// response, until it is killed.
//   vtim_test_stream_client ADDRESS X Y IDLE_TIMEOUT_S
#include <cstdio>
#include <cstdlib>

#include "support/terrain_client.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: vtim_test_stream_client ADDRESS X Y IDLE_TIMEOUT_S\n");
    return 2;
  }
  const double x0 = std::atof(argv[2]), y = std::atof(argv[3]);
  auto stub = vtim::testing::Connect(argv[1]);
  grpc::Status opened;
  const std::string session = vtim::testing::OpenSession(stub.get(), "killed client", 1, std::atof(argv[4]), &opened);
  if (session.empty()) {
    std::fprintf(stderr, "OpenSession: %s\n", opened.error_message().c_str());
    return 1;
  }
  std::printf("session %s\n", session.c_str());
  std::fflush(stdout);
  grpc::ClientContext ctx;
  auto stream = stub->StreamWheels(&ctx);
  for (uint64_t k = 0;; ++k) {
    if (!stream->Write(vtim::testing::RollingStep(session, x0 + 0.01 * double(k), y, k))) break;
    vtim::v1::StepWheelsResponse resp;
    if (!stream->Read(&resp)) break;
    std::printf("step %llu\n", static_cast<unsigned long long>(resp.step()));
    std::fflush(stdout);
  }
  const grpc::Status s = stream->Finish();
  std::fprintf(stderr, "stream ended: %s\n", s.error_message().c_str());
  return 1;
}
