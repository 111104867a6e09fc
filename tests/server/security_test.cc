// Transport security on a real server over loopback: certificates made at run time
// by the openssl command (a CA, a server certificate for 127.0.0.1 and localhost, a
// client certificate, and a second CA that signed nothing the server has), real gRPC
// TLS channels, a real tokens file, and the real vtim-server binary for its log and
// its refusal to serve a non-loopback address without TLS and tokens.
#include <fcntl.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <set>
#include <thread>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/server/method_roles.h"
#include "vtim/server/server.h"
#include "vtim/server/token_table.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::TempDir;

// Random-looking, so that no 8 characters of one occur in a message by chance.
const std::string kReadToken = "r3Ad9Qk2Zp7Lm4Xv8Bn1";
const std::string kWriteToken = "W8tq5Hc2Jy6Ds9Fg3Ke7";
const std::string kWrongToken = "W8tq5Hc2Jy6Ds9Fg3Ke8";  // one character off kWriteToken
const std::string kOtherWriteToken = "Zr4Lp8Vn2Qx6Bt1Mw9Cs";  // a second simulator's

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteFile(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// Runs a shell command, its output to `log`; false (with the log) when it fails.
::testing::AssertionResult Run(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " >>" + log + " 2>&1").c_str());
  if (rc == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << command << " failed (" << rc << "):\n" << ReadFile(log);
}

// The certificates: EC P-256 keys (quick to make), valid for two days.
::testing::AssertionResult MakeCertificates(const TempDir& dir) {
  const std::string d = dir.path().string() + "/", log = d + "openssl.log";
  const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -noenc";
  WriteFile(d + "server.ext", "subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n");
  WriteFile(d + "client.ext", "extendedKeyUsage=clientAuth\n");
  for (const std::string& c : {
           "openssl req -x509 " + key + " -keyout " + d + "ca.key -out " + d + "ca.pem -days 2 -subj /CN=vtim-test-ca",
           "openssl req -x509 " + key + " -keyout " + d + "other.key -out " + d + "other.pem -days 2 -subj /CN=other-ca",
           "openssl req " + key + " -keyout " + d + "server.key -out " + d + "server.csr -subj /CN=localhost",
           "openssl x509 -req -in " + d + "server.csr -CA " + d + "ca.pem -CAkey " + d + "ca.key -CAcreateserial -out " +
               d + "server.pem -days 2 -extfile " + d + "server.ext",
           "openssl req " + key + " -keyout " + d + "client.key -out " + d + "client.csr -subj /CN=vtim-test-client",
           "openssl x509 -req -in " + d + "client.csr -CA " + d + "ca.pem -CAkey " + d + "ca.key -CAcreateserial -out " +
               d + "client.pem -days 2 -extfile " + d + "client.ext",
       }) {
    ::testing::AssertionResult r = Run(c, log);
    if (!r) return r;
  }
  return ::testing::AssertionSuccess();
}

// A unary call of any method by name, with an empty request (or `request`);
// `token` empty: no authorization metadata.
grpc::Status GenericCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                         const std::string& token, const std::string& request = "", std::string* reply = nullptr) {
  grpc::GenericStub stub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  grpc::Slice slice(request);
  grpc::ByteBuffer in(&slice, 1), out;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(&ctx, method, grpc::StubOptions(), &in, &out, [&](grpc::Status s) {
    std::lock_guard<std::mutex> lock(mu);
    status = s;
    done = true;
    cv.notify_one();
  });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  if (reply && status.ok()) {
    std::vector<grpc::Slice> slices;
    if (out.Dump(&slices).ok()) {
      for (const auto& s : slices) reply->append(reinterpret_cast<const char*>(s.begin()), s.size());
    }
  }
  return status;
}

// vtim.v1.Terrain as proto/vtim/v1/terrain.proto declares it: every RPC.
const google::protobuf::ServiceDescriptor* TerrainDescriptor() {
  return v1::QueryRequest::descriptor()->file()->FindServiceByName("Terrain");
}

// No token, nor any 8 consecutive characters of one, is in `text`.
void ExpectNoToken(const std::string& text) {
  for (const std::string& t : {kReadToken, kWriteToken, kWrongToken}) {
    for (size_t i = 0; i + 8 <= t.size(); ++i) {
      EXPECT_EQ(text.find(t.substr(i, 8)), std::string::npos) << "'" << t.substr(i, 8) << "' in:\n" << text;
    }
  }
}

class SecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_TRUE(MakeCertificates(*dir_));
    ASSERT_TRUE(testing::MakeDemoDatabase(File("demo.sqlite")).ok());
    WriteFile(File("tokens.txt"), "# vtim test tokens\n\nread " + kReadToken + "\n  write   " + kWriteToken +
                                      "  \nwrite " + kOtherWriteToken + "\n");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string File(const std::string& name) { return dir_->File(name); }

  // TLS and tokens on a free loopback port.
  static ServerOptions SecuredOptions() {
    ServerOptions o;
    o.db_path = File("demo.sqlite");
    o.listen = "127.0.0.1:0";
    o.checkpoint_interval_s = 0;
    o.tls_cert_path = File("server.pem");
    o.tls_key_path = File("server.key");
    o.tokens_path = File("tokens.txt");
    return o;
  }
  void Start(const ServerOptions& o) {
    auto s = Server::Start(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(s).value();
  }
  void SetUp() override { Start(SecuredOptions()); }
  void TearDown() override { Stop(); }
  void Stop() {
    if (!server_) return;
    server_->Shutdown();
    server_->Wait();
    server_.reset();
  }

  // A TLS channel trusting `ca` (and presenting the client certificate when asked).
  std::shared_ptr<grpc::Channel> TlsChannel(const std::string& ca = "ca.pem", bool client_certificate = false) {
    return TlsChannelTo(server_->port(), ca, client_certificate);
  }
  static std::shared_ptr<grpc::Channel> TlsChannelTo(int port, const std::string& ca = "ca.pem",
                                                     bool client_certificate = false) {
    grpc::SslCredentialsOptions o;
    o.pem_root_certs = ReadFile(File(ca));
    if (client_certificate) {
      o.pem_private_key = ReadFile(File("client.key"));
      o.pem_cert_chain = ReadFile(File("client.pem"));
    }
    return grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::SslCredentials(o));
  }
  static void Authorize(grpc::ClientContext* ctx, const std::string& token) {
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
  }
  static v1::QueryRequest Line() {
    v1::QueryRequest q;
    q.set_terrain("demo");
    for (int i = 0; i < 5; ++i) {
      q.add_x(20.0 + 7.0 * i);
      q.add_y(30.0 + 2.0 * i);
    }
    q.set_fields(v1::QUERY_FIELD_HEIGHT);
    return q;
  }
  grpc::Status Query(const std::shared_ptr<grpc::Channel>& channel, const std::string& token,
                     v1::QueryResponse* resp) {
    grpc::ClientContext ctx;
    Authorize(&ctx, token);
    return v1::Terrain::NewStub(channel)->Query(&ctx, Line(), resp);
  }
  grpc::Status OpenSession(const std::shared_ptr<grpc::Channel>& channel, const std::string& token, int wheels,
                           std::string* session) {
    v1::OpenSessionRequest req;
    req.set_name("security test");
    req.set_terrain("demo");
    for (int i = 0; i < wheels; ++i) {
      v1::TireSpec* t = req.add_wheels()->mutable_tire();
      t->set_preset("paper");
      t->set_rings(12);
      t->set_elements(72);
      t->set_radial_stiffness(5000);
    }
    v1::OpenSessionResponse resp;
    grpc::ClientContext ctx;
    Authorize(&ctx, token);
    grpc::Status s = v1::Terrain::NewStub(channel)->OpenSession(&ctx, req, &resp);
    *session = resp.session();
    return s;
  }

  static TempDir* dir_;
  std::unique_ptr<Server> server_;
};
TempDir* SecurityTest::dir_ = nullptr;

TEST_F(SecurityTest, ACallWithoutATokenIsUnauthenticated) {
  v1::QueryResponse resp;
  grpc::Status s = Query(TlsChannel(), "", &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  EXPECT_NE(s.error_message().find("authorization: Bearer TOKEN"), std::string::npos) << s.error_message();
  EXPECT_EQ(resp.height_size(), 0);
}

TEST_F(SecurityTest, AWrongOrMalformedTokenIsUnauthenticatedAndNotEchoed) {
  auto channel = TlsChannel();
  v1::QueryResponse resp;
  grpc::Status s = Query(channel, kWrongToken, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(s.error_message().find("not one this server accepts"), std::string::npos) << s.error_message();
  ExpectNoToken(s.error_message());
  // A prefix of a real token, the token without its scheme, and another scheme.
  EXPECT_EQ(Query(channel, kWriteToken.substr(0, kWriteToken.size() - 1), &resp).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  for (const std::string& value : {kWriteToken, "Basic " + kWriteToken}) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", value);
    s = v1::Terrain::NewStub(channel)->Query(&ctx, Line(), &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_NE(s.error_message().find("must be 'Bearer TOKEN'"), std::string::npos) << s.error_message();
    ExpectNoToken(s.error_message());
  }
  // Two authorization entries, one of them right: refused, not the better of the two.
  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + kWrongToken);
  ctx.AddMetadata("authorization", "Bearer " + kWriteToken);
  s = v1::Terrain::NewStub(channel)->Query(&ctx, Line(), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
}

TEST_F(SecurityTest, AReadTokenQueriesButCannotOpenASession) {
  auto channel = TlsChannel();
  v1::QueryResponse resp;
  grpc::Status s = Query(channel, kReadToken, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(resp.height_size(), 5);
  EXPECT_NEAR(resp.height(0), tools::DemoBaseHeight(20.0, 30.0), 2e-4);
  std::string session;
  s = OpenSession(channel, kReadToken, 1, &session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "/vtim.v1.Terrain/OpenSession needs the write role; this token has the read role");
  EXPECT_TRUE(session.empty());
  ExpectNoToken(s.error_message());
}

TEST_F(SecurityTest, AWriteTokenOverTlsQueriesStepsAndAppliesLoads) {
  auto channel = TlsChannel();
  auto stub = v1::Terrain::NewStub(channel);
  v1::QueryResponse ground;
  ASSERT_TRUE(Query(channel, kWriteToken, &ground).ok());
  std::string session;
  grpc::Status s = OpenSession(channel, kWriteToken, 1, &session);
  ASSERT_TRUE(s.ok()) << s.error_message();

  // One wheel pressed 3 cm into the ground at (60, 40), rolling east.
  const double x = 60, y = 40;
  v1::StepWheelsRequest step;
  step.set_session(session);
  step.set_dt(0.02);
  v1::WheelState* w = step.add_wheels();
  w->set_x(x);
  w->set_y(y);
  w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
  w->set_qw(1);
  w->set_vx(0.5);
  w->set_wy(0.5 / 0.43);
  v1::StepWheelsResponse stepped;
  grpc::ClientContext step_ctx;
  Authorize(&step_ctx, kWriteToken);
  s = stub->StepWheels(&step_ctx, step, &stepped);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_GE(stepped.step(), 1u);
  ASSERT_EQ(stepped.wheels_size(), 1);
  EXPECT_GT(stepped.wheels(0).fz(), 1000.0);

  v1::ApplyLoadsRequest loads;
  loads.set_session(session);
  loads.set_dt(0.1);
  v1::SurfaceLoad* l = loads.add_loads();
  l->set_x(150);
  l->set_y(50);
  l->set_area(0.0025);
  l->set_fz(0.0025 * 400e3);
  v1::ApplyLoadsResponse applied;
  grpc::ClientContext loads_ctx;
  Authorize(&loads_ctx, kWriteToken);
  s = stub->ApplyLoads(&loads_ctx, loads, &applied);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(applied.step(), stepped.step() + 1);
  ASSERT_EQ(applied.loads_size(), 1);
  EXPECT_GT(applied.max_stress(), 1e4);  // Pa: the soil step ran under the load
}

// A session is bound to the token that opened it: another write token may neither
// step it, nor load through it, nor close it (PERMISSION_DENIED), and changes nothing.
TEST_F(SecurityTest, AnotherWriteTokenCannotStepLoadOrCloseASession) {
  auto channel = TlsChannel();
  auto stub = v1::Terrain::NewStub(channel);
  std::string session;
  grpc::Status s = OpenSession(channel, kWriteToken, 1, &session);
  ASSERT_TRUE(s.ok()) << s.error_message();
  v1::StepWheelsRequest step;
  step.set_session(session);
  step.set_dt(0.02);
  v1::WheelState* w = step.add_wheels();
  w->set_x(70);
  w->set_y(40);
  w->set_z(tools::DemoBaseHeight(70, 40) + 0.4572 - 0.03);
  w->set_qw(1);
  auto call_step = [&](const std::string& token, v1::StepWheelsResponse* out) {
    grpc::ClientContext ctx;
    Authorize(&ctx, token);
    return stub->StepWheels(&ctx, step, out);
  };
  v1::StepWheelsResponse stepped;
  s = call_step(kOtherWriteToken, &stepped);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  EXPECT_NE(s.error_message().find("session: opened with another token"), std::string::npos) << s.error_message();
  v1::ApplyLoadsRequest loads;
  loads.set_session(session);
  loads.set_dt(0.1);
  v1::SurfaceLoad* l = loads.add_loads();
  l->set_x(70);
  l->set_y(40);
  l->set_area(0.0025);
  l->set_fz(0.0025 * 400e3);
  v1::ApplyLoadsResponse applied;
  grpc::ClientContext loads_ctx;
  Authorize(&loads_ctx, kOtherWriteToken);
  EXPECT_EQ(stub->ApplyLoads(&loads_ctx, loads, &applied).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  v1::CloseSessionRequest close;
  close.set_session(session);
  v1::CloseSessionResponse closed;
  grpc::ClientContext close_ctx;
  Authorize(&close_ctx, kOtherWriteToken);
  EXPECT_EQ(stub->CloseSession(&close_ctx, close, &closed).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  // Its own token steps it (the refused calls took no step number) and closes it.
  s = call_step(kWriteToken, &stepped);
  ASSERT_TRUE(s.ok()) << s.error_message();
  grpc::ClientContext own_close;
  Authorize(&own_close, kWriteToken);
  EXPECT_TRUE(stub->CloseSession(&own_close, close, &closed).ok());
}

// Every RPC of the service, the health service and reflection, called by name:
// no token is refused everywhere; a read token only on the write methods; a write
// token nowhere. (An empty request fails on its own for most methods; only the
// security codes count here.)
TEST_F(SecurityTest, EveryMethodChecksTheRoleOfItsToken) {
  auto channel = TlsChannel();
  const google::protobuf::ServiceDescriptor* service = TerrainDescriptor();
  ASSERT_NE(service, nullptr);
  ASSERT_GE(service->method_count(), 14);
  auto security_code = [](grpc::StatusCode c) {
    return c == grpc::StatusCode::UNAUTHENTICATED || c == grpc::StatusCode::PERMISSION_DENIED;
  };
  for (int i = 0; i < service->method_count(); ++i) {
    const std::string method = "/" + service->full_name() + "/" + service->method(i)->name();
    const std::optional<Role> role = RequiredRole(method);
    ASSERT_TRUE(role.has_value()) << method;
    EXPECT_EQ(GenericCall(channel, method, "").error_code(), grpc::StatusCode::UNAUTHENTICATED) << method;
    EXPECT_EQ(GenericCall(channel, method, kWrongToken).error_code(), grpc::StatusCode::UNAUTHENTICATED) << method;
    const grpc::Status read = GenericCall(channel, method, kReadToken);
    if (*role == Role::kWrite) {
      EXPECT_EQ(read.error_code(), grpc::StatusCode::PERMISSION_DENIED) << method << ": " << read.error_message();
    } else {
      EXPECT_FALSE(security_code(read.error_code())) << method << ": " << read.error_message();
    }
    const grpc::Status write = GenericCall(channel, method, kWriteToken);
    EXPECT_FALSE(security_code(write.error_code())) << method << ": " << write.error_message();
  }
  // A method of no role is refused even to a write token (fail closed).
  EXPECT_EQ(GenericCall(channel, "/vtim.v1.Terrain/DropAllTables", kWriteToken).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);

  // Health: HealthCheckRequest{} in, HealthCheckResponse{status: SERVING} (08 01) out.
  std::string reply;
  EXPECT_EQ(GenericCall(channel, "/grpc.health.v1.Health/Check", "").error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(GenericCall(channel, "/grpc.health.v1.Health/Check", kReadToken, "", &reply).ok());
  EXPECT_EQ(reply, std::string("\x08\x01", 2));
  // Reflection: ServerReflectionRequest{list_services: ""} (field 7) lists the service.
  const std::string list_services("\x3a\x00", 2);
  const std::string reflection = "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo";
  EXPECT_EQ(GenericCall(channel, reflection, "", list_services).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  reply.clear();
  ASSERT_TRUE(GenericCall(channel, reflection, kReadToken, list_services, &reply).ok());
  EXPECT_NE(reply.find("vtim.v1.Terrain"), std::string::npos);
}

TEST_F(SecurityTest, APlaintextClientCannotTalkToTheTlsServer) {
  auto plain = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials());
  v1::QueryResponse resp;
  grpc::Status s = Query(plain, kWriteToken, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  EXPECT_EQ(resp.height_size(), 0);
}

TEST_F(SecurityTest, AClientThatTrustsAnotherCaIsRefused) {
  v1::QueryResponse resp;
  grpc::Status s = Query(TlsChannel("other.pem"), kWriteToken, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
}

TEST_F(SecurityTest, MutualTlsNeedsAClientCertificateSignedByTheClientCa) {
  Stop();
  ServerOptions o = SecuredOptions();
  o.tls_client_ca_path = File("ca.pem");
  Start(o);
  EXPECT_EQ(server_->security(), "mutual TLS, 3 tokens");
  v1::QueryResponse resp;
  grpc::Status s = Query(TlsChannel("ca.pem", /*client_certificate=*/false), kReadToken, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  s = Query(TlsChannel("ca.pem", /*client_certificate=*/true), kReadToken, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(resp.height_size(), 5);
  // The certificate alone is not enough: the token is still checked.
  s = Query(TlsChannel("ca.pem", /*client_certificate=*/true), "", &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(SecurityTest, ANonLoopbackAddressIsServedOnlyWithTlsAndTokens) {
  ServerOptions o = SecuredOptions();
  o.listen = "0.0.0.0:0";
  o.tls_cert_path = o.tls_key_path = o.tokens_path = "";
  StatusOr<std::unique_ptr<Server>> refused = Server::Start(o);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("--listen 0.0.0.0:0 is not a loopback address"), std::string::npos);
  EXPECT_NE(refused.status().message().find("missing: --tls-cert FILE, --tls-key FILE, --tokens FILE"),
            std::string::npos)
      << refused.status().message();
  o.tls_cert_path = File("server.pem");
  o.tls_key_path = File("server.key");
  refused = Server::Start(o);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("missing: --tokens FILE"), std::string::npos)
      << refused.status().message();
  o = SecuredOptions();
  o.listen = "0.0.0.0:0";
  o.tls_cert_path = "";
  refused = Server::Start(o);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("missing: --tls-cert FILE"), std::string::npos)
      << refused.status().message();
  EXPECT_EQ(refused.status().message().find("--tokens"), std::string::npos) << refused.status().message();

  // With all three it serves (every interface, so also 127.0.0.1), and enforces them.
  Stop();
  o = SecuredOptions();
  o.listen = "0.0.0.0:0";
  Start(o);
  v1::QueryResponse resp;
  EXPECT_TRUE(Query(TlsChannel(), kReadToken, &resp).ok());
  EXPECT_EQ(Query(TlsChannel(), "", &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(SecurityTest, OptionsThatCannotWorkAloneAreRefusedNamingTheOption) {
  struct Case {
    std::string cert, key, ca, tokens, words;
  };
  const Case cases[] = {
      {"", "", "", File("tokens.txt"), "--tokens needs --tls-cert FILE and --tls-key FILE"},
      {File("server.pem"), "", "", "", "--tls-cert needs --tls-key FILE"},
      {"", File("server.key"), "", "", "--tls-key needs --tls-cert FILE"},
      {"", "", File("ca.pem"), "", "--tls-client-ca needs --tls-cert FILE and --tls-key FILE"},
      {File("server.pem"), File("client.key"), "", "", "--tls-key " + File("client.key") +
                                                           ": does not match the certificate of --tls-cert"},
      {File("server.key"), File("server.key"), "", "", "--tls-cert " + File("server.key") + ": no PEM certificate"},
      {File("server.pem"), File("server.pem"), "", "", "--tls-key " + File("server.pem") + ": no unencrypted PEM"},
      {File("nothing.pem"), File("server.key"), "", "", "--tls-cert " + File("nothing.pem") + ": no such file"},
      {File("server.pem"), File("server.key"), File("server.key"), "", "--tls-client-ca " + File("server.key")},
      {File("server.pem"), File("server.key"), "", File("nothing.txt"), "--tokens: " + File("nothing.txt") + ": no such file"},
  };
  for (const Case& c : cases) {
    ServerOptions o = SecuredOptions();
    o.tls_cert_path = c.cert;
    o.tls_key_path = c.key;
    o.tls_client_ca_path = c.ca;
    o.tokens_path = c.tokens;
    StatusOr<std::unique_ptr<Server>> s = Server::Start(o);
    ASSERT_FALSE(s.ok()) << c.words;
    EXPECT_NE(s.status().message().find(c.words), std::string::npos) << s.status().message();
  }
  // TLS without tokens on loopback: encrypted, and every call allowed.
  Stop();
  ServerOptions o = SecuredOptions();
  o.tokens_path = "";
  Start(o);
  EXPECT_EQ(server_->security(), "TLS, no tokens");
  v1::QueryResponse resp;
  EXPECT_TRUE(Query(TlsChannel(), "", &resp).ok());
}

TEST(TokensFile, ParsesRolesSkippingCommentsAndBlankLines) {
  StatusOr<TokenTable> t = TokenTable::Parse(
      "# operators\n\n   \nread " + kReadToken + "\r\n\twrite\t" + kWriteToken + "\n  # write nothing\n", "t.txt");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->size(), 2u);
  EXPECT_EQ(t->Lookup(kReadToken), Role::kRead);
  EXPECT_EQ(t->Lookup(kWriteToken), Role::kWrite);
  EXPECT_EQ(t->Lookup(kWrongToken), Role::kNone);
  EXPECT_EQ(t->Lookup(kReadToken.substr(1)), Role::kNone);
  EXPECT_EQ(t->Lookup(kReadToken + "x"), Role::kNone);
  EXPECT_EQ(t->Lookup(""), Role::kNone);
  EXPECT_TRUE(Grants(Role::kWrite, Role::kRead));
  EXPECT_FALSE(Grants(Role::kRead, Role::kWrite));
  EXPECT_FALSE(Grants(Role::kNone, Role::kRead));
}

TEST(TokensFile, ABadLineIsAnErrorNamingTheFileAndLineButNotTheToken) {
  const std::string good = "write " + kWriteToken + "\n# comment\n";
  struct Case {
    std::string text, words;
  };
  const Case cases[] = {
      {good + "read short-token\n", "t.txt:3: the token has 11 characters; at least 16 are required"},
      {good + "admin " + kReadToken + "\n", "t.txt:3: the first field must be the role, 'read' or 'write'"},
      {good + kReadToken + " read\n", "t.txt:3: the first field must be the role"},
      {good + kReadToken + "\n", "t.txt:3: expected 'read TOKEN' or 'write TOKEN' (2 fields), found 1 fields"},
      {good + "read " + kReadToken + " # reader\n", "t.txt:3: expected 'read TOKEN' or 'write TOKEN' (2 fields), found 4"},
      {good + "read " + kReadToken + "\xc3\xa9\n", "t.txt:3: the token has a character outside printable ASCII"},
      {good + "\nread " + kWriteToken + "\n", "t.txt:4: the same token is already on line 1"},
      {"# nothing but comments\n\n", "t.txt: no tokens"},
  };
  for (const Case& c : cases) {
    StatusOr<TokenTable> t = TokenTable::Parse(c.text, "t.txt");
    ASSERT_FALSE(t.ok()) << c.words;
    EXPECT_EQ(t.status().code(), Status::Code::kInvalidArgument);
    EXPECT_NE(t.status().message().find(c.words), std::string::npos) << t.status().message();
    ExpectNoToken(t.status().message());
  }
  // From a file: its path and the line.
  TempDir dir;
  const std::string path = dir.File("tokens.txt");
  WriteFile(path, good + "read " + kReadToken + "\nwrite tooshort\n");
  StatusOr<TokenTable> loaded = TokenTable::Load(path);
  ASSERT_FALSE(loaded.ok());
  EXPECT_NE(loaded.status().message().find(path + ":4: the token has 8 characters"), std::string::npos)
      << loaded.status().message();
}

TEST(MethodRoles, EveryRpcOfTheServiceHasARoleAndEveryRoleAnRpc) {
  const google::protobuf::ServiceDescriptor* service = TerrainDescriptor();
  ASSERT_NE(service, nullptr);
  std::set<std::string> rpcs;
  for (int i = 0; i < service->method_count(); ++i) {
    const std::string method = "/" + service->full_name() + "/" + service->method(i)->name();
    rpcs.insert(method);
    EXPECT_TRUE(RequiredRole(method).has_value()) << method << " has no role in server/src/method_roles.cc";
  }
  const std::string prefix = "/" + service->full_name() + "/";
  for (const MethodRole& m : MethodRoles()) {
    EXPECT_TRUE(m.role == Role::kRead || m.role == Role::kWrite) << m.method;
    if (m.method.substr(0, prefix.size()) == prefix) {
      EXPECT_EQ(rpcs.count(std::string(m.method)), 1u) << m.method << " is not an RPC of " << service->full_name();
    }
  }
  EXPECT_EQ(RequiredRole("/vtim.v1.Terrain/Query"), Role::kRead);
  EXPECT_EQ(RequiredRole("/vtim.v1.Terrain/StepWheels"), Role::kWrite);
  EXPECT_EQ(RequiredRole("/grpc.health.v1.Health/Check"), Role::kRead);
  EXPECT_FALSE(RequiredRole("/vtim.v1.Terrain/Nope").has_value());
  EXPECT_FALSE(RequiredRole("").has_value());
}

// vtim-server as its own process, stdout and stderr into one log file.
class ServerProcess {
 public:
  ServerProcess(const std::vector<std::string>& args, const std::string& log) : log_(log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      setenv("GRPC_VERBOSITY", "DEBUG", 1);  // gRPC's own log too, at its most verbose level
      std::vector<char*> argv{const_cast<char*>(VTIM_SERVER_BIN)};
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(VTIM_SERVER_BIN, argv.data());
      _exit(127);
    }
  }
  ~ServerProcess() { Stop(SIGKILL); }
  // The port from "listening on HOST:PORT", 0 when the process ends without it.
  int WaitForPort() {
    for (int i = 0; i < 600; ++i) {
      const std::string text = ReadFile(log_);
      const size_t at = text.find("listening on ");
      const size_t colon = at == std::string::npos ? at : text.find_first_of(":\n", at + 13);
      if (colon != std::string::npos && text[colon] == ':' && text.find('\n', colon) != std::string::npos) {
        return std::atoi(text.c_str() + colon + 1);
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        return 0;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return 0;
  }
  // Sends `signal` (none when 0) and returns the exit status (-1 unless it exited).
  int Stop(int signal) {
    if (pid_ > 0) {
      if (signal != 0) kill(pid_, signal);
      int status = 0;
      waitpid(pid_, &status, 0);
      pid_ = -1;
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    return exit_status_;
  }

 private:
  std::string log_;
  pid_t pid_ = -1;
  int exit_status_ = -1;
};

// The same certificates and tokens, a database of its own, and no server in the
// test's process.
class ServerProcessTest : public SecurityTest {
 protected:
  void SetUp() override {}
};

TEST_F(ServerProcessTest, RefusesANonLoopbackAddressWithoutTlsAndTokens) {
  ServerProcess p({"--db", File("demo.sqlite"), "--listen", "0.0.0.0:0"}, File("refused.log"));
  EXPECT_EQ(p.WaitForPort(), 0);
  EXPECT_EQ(p.Stop(0), 1);
  const std::string log = ReadFile(File("refused.log"));
  EXPECT_NE(log.find("--listen 0.0.0.0:0 is not a loopback address"), std::string::npos) << log;
  EXPECT_NE(log.find("missing: --tls-cert FILE, --tls-key FILE, --tokens FILE"), std::string::npos) << log;
}

TEST_F(ServerProcessTest, AMalformedTokensFileStopsItNamingTheLine) {
  WriteFile(File("bad-tokens.txt"), "read " + kReadToken + "\n\nwrite " + kWriteToken + " extra\n");
  ServerProcess p({"--db", File("demo.sqlite"), "--listen", "127.0.0.1:0", "--tls-cert", File("server.pem"),
                   "--tls-key", File("server.key"), "--tokens", File("bad-tokens.txt")},
                  File("bad-tokens.log"));
  EXPECT_EQ(p.WaitForPort(), 0);
  EXPECT_EQ(p.Stop(0), 1);
  const std::string log = ReadFile(File("bad-tokens.log"));
  EXPECT_NE(log.find("--tokens: " + File("bad-tokens.txt") + ":3: expected 'read TOKEN' or 'write TOKEN'"),
            std::string::npos)
      << log;
  ExpectNoToken(log);
}

// Good, wrong and under-privileged tokens, then a clean stop: the log says what was
// refused, and no token, nor a part of one, is in it.
TEST_F(ServerProcessTest, NeverLogsAToken) {
  const std::string log_path = File("server.log");
  ServerProcess p({"--db", File("demo.sqlite"), "--listen", "127.0.0.1:0", "--checkpoint-interval", "0",
                   "--tls-cert", File("server.pem"), "--tls-key", File("server.key"), "--tokens", File("tokens.txt")},
                  log_path);
  const int port = p.WaitForPort();
  ASSERT_GT(port, 0) << ReadFile(log_path);
  auto channel = TlsChannelTo(port);
  v1::QueryResponse resp;
  ASSERT_TRUE(Query(channel, kReadToken, &resp).ok());
  ASSERT_TRUE(Query(channel, kWriteToken, &resp).ok());
  EXPECT_EQ(Query(channel, kWrongToken, &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  std::string session;
  EXPECT_EQ(OpenSession(channel, kReadToken, 0, &session).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  ASSERT_TRUE(OpenSession(channel, kWriteToken, 0, &session).ok());
  EXPECT_EQ(GenericCall(channel, "/vtim.v1.Terrain/Nope", kWriteToken).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(p.Stop(SIGTERM), 0);

  const std::string log = ReadFile(log_path);
  EXPECT_NE(log.find("; TLS, 3 tokens\nlistening on 127.0.0.1:"), std::string::npos) << log;
  EXPECT_NE(log.find("vtim-server: refused a call to /vtim.v1.Terrain/Query: UNAUTHENTICATED: "
                     "the token is not one this server accepts"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("vtim-server: stopped"), std::string::npos) << log;
  ExpectNoToken(log);
}

}  // namespace
}  // namespace vtim
