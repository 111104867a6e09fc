// A real vtim server on a free loopback port, over a real database file, called
// through real gRPC channels.
#include "vtim/server/server.h"

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <cmath>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/db/store.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::TempDir;

class ServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    db_ = dir_->File("demo.sqlite");
    ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    ServerOptions o;
    o.db_path = db_;
    o.listen = "127.0.0.1:0";
    o.engine.max_query_points = 1000;
    auto s = Server::Start(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(s).value();
    channel_ = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::Terrain::NewStub(channel_);
  }
  void TearDown() override {
    server_->Shutdown();
    server_->Wait();
  }
  grpc::Status Query(const v1::QueryRequest& req, v1::QueryResponse* resp) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return stub_->Query(&ctx, req, resp);
  }
  static v1::QueryRequest Line(int n) {
    v1::QueryRequest req;
    req.set_terrain("demo");
    for (int i = 0; i < n; ++i) {
      req.add_x(10.0 + 3.7 * i);
      req.add_y(20.0 + 1.3 * i);
    }
    return req;
  }
  // After every refusal the server must still answer a good query.
  void ExpectStillServing() {
    v1::QueryResponse resp;
    grpc::Status s = Query(Line(3), &resp);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_NEAR(resp.height(2), tools::DemoBaseHeight(17.4, 22.6), 2e-4);
  }
  void ExpectRefused(const v1::QueryRequest& req, grpc::StatusCode code, const std::string& words) {
    v1::QueryResponse resp;
    grpc::Status s = Query(req, &resp);
    EXPECT_EQ(s.error_code(), code) << s.error_message();
    EXPECT_NE(s.error_message().find(words), std::string::npos) << s.error_message();
    ExpectStillServing();
  }

  static TempDir* dir_;
  static std::string db_;
  std::unique_ptr<Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
};
TempDir* ServerTest::dir_ = nullptr;
std::string ServerTest::db_;

TEST_F(ServerTest, ListsAndDescribesTheTerrain) {
  grpc::ClientContext ctx;
  v1::ListTerrainsResponse list;
  ASSERT_TRUE(stub_->ListTerrains(&ctx, v1::ListTerrainsRequest(), &list).ok());
  ASSERT_EQ(list.terrains_size(), 1);
  EXPECT_EQ(list.terrains(0).name(), "demo");
  grpc::ClientContext ctx2;
  v1::GetTerrainInfoRequest req;
  req.set_terrain("demo");
  v1::TerrainInfo info;
  ASSERT_TRUE(stub_->GetTerrainInfo(&ctx2, req, &info).ok());
  EXPECT_EQ(info.crs(), "LOCAL");
  EXPECT_DOUBLE_EQ(info.extent().max_x(), 400.0);
  EXPECT_DOUBLE_EQ(info.extent().max_y(), 300.0);
  EXPECT_EQ(info.nodes_x(), 801u);
  EXPECT_EQ(info.nurbs_patch_count(), 9u);
  EXPECT_EQ(info.layer_thickness_size(), tools::kDemoLayers);
  EXPECT_DOUBLE_EQ(info.soil_grid_spacing(), tools::kDemoSoilSpacing);
  grpc::ClientContext ctx3;
  req.set_terrain("nowhere");
  grpc::Status s = stub_->GetTerrainInfo(&ctx3, req, &info);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerTest, QueryAnswersEveryFieldForEveryPoint) {
  v1::QueryResponse resp;
  ASSERT_TRUE(Query(Line(50), &resp).ok());
  ASSERT_EQ(resp.height_size(), 50);
  ASSERT_EQ(resp.uscs_size(), 50);
  for (int i = 0; i < 50; ++i) {
    const double x = 10.0 + 3.7 * i, y = 20.0 + 1.3 * i;
    EXPECT_NEAR(resp.height(i), tools::DemoBaseHeight(x, y), 2e-4);
    EXPECT_EQ(resp.height_change(i), 0.0f);
    EXPECT_DOUBLE_EQ(resp.undisturbed_height(i), resp.height(i));
    EXPECT_NEAR(resp.rci(i), 40.0 + 120.0 * x / 400.0, 0.1);
    EXPECT_EQ(resp.uscs(i), x < 180 ? v1::USCS_CL : resp.uscs(i));
    const double n2 = resp.normal_x(i) * resp.normal_x(i) + resp.normal_y(i) * resp.normal_y(i) +
                      resp.normal_z(i) * resp.normal_z(i);
    EXPECT_NEAR(n2, 1.0, 1e-5);
  }
}

TEST_F(ServerTest, QueryReturnsOnlyTheFieldsAskedFor) {
  v1::QueryRequest req = Line(4);
  req.set_fields(v1::QUERY_FIELD_HEIGHT | v1::QUERY_FIELD_USCS);
  v1::QueryResponse resp;
  ASSERT_TRUE(Query(req, &resp).ok());
  EXPECT_EQ(resp.height_size(), 4);
  EXPECT_EQ(resp.uscs_size(), 4);
  EXPECT_EQ(resp.normal_z_size(), 0);
  EXPECT_EQ(resp.rci_size(), 0);
}

TEST_F(ServerTest, AnEmptyBatchIsAnEmptyAnswer) {
  v1::QueryResponse resp;
  ASSERT_TRUE(Query(Line(0), &resp).ok());
  EXPECT_EQ(resp.height_size(), 0);
}

TEST_F(ServerTest, BadQueriesAreRefusedNamingTheFieldAndTheServerGoesOn) {
  v1::QueryRequest nan = Line(5);
  nan.set_x(3, std::nan(""));
  ExpectRefused(nan, grpc::StatusCode::INVALID_ARGUMENT, "x[3]");
  v1::QueryRequest inf = Line(5);
  inf.set_y(1, INFINITY);
  ExpectRefused(inf, grpc::StatusCode::INVALID_ARGUMENT, "y[1]");
  v1::QueryRequest lengths = Line(5);
  lengths.add_x(1.0);
  ExpectRefused(lengths, grpc::StatusCode::INVALID_ARGUMENT, "x has 6 values and y has 5");
  v1::QueryRequest unknown = Line(2);
  unknown.set_terrain("atlantis");
  ExpectRefused(unknown, grpc::StatusCode::NOT_FOUND, "atlantis");
  v1::QueryRequest unnamed = Line(2);
  unnamed.clear_terrain();
  ExpectRefused(unnamed, grpc::StatusCode::INVALID_ARGUMENT, "terrain");
  v1::QueryRequest outside = Line(5);
  outside.set_x(4, 400.5);
  ExpectRefused(outside, grpc::StatusCode::OUT_OF_RANGE, "point 4");
  ExpectRefused(outside, grpc::StatusCode::OUT_OF_RANGE, "x in [0, 400]");
  ExpectRefused(Line(1001), grpc::StatusCode::INVALID_ARGUMENT, "limit of 1000 points");
  v1::QueryRequest fields = Line(2);
  fields.set_fields(1u << 10);
  ExpectRefused(fields, grpc::StatusCode::INVALID_ARGUMENT, "fields");
}

TEST_F(ServerTest, ManyClientsQueryAtOnce) {
  std::vector<std::thread> clients;
  std::atomic<int> failures{0};
  for (int c = 0; c < 8; ++c) {
    clients.emplace_back([&, c] {
      auto stub = v1::Terrain::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
      for (int round = 0; round < 10; ++round) {
        v1::QueryRequest req;
        req.set_terrain("demo");
        for (int i = 0; i < 200; ++i) {
          req.add_x(std::fmod(37.0 * c + 1.9 * i + 13.0 * round, 399.0));
          req.add_y(std::fmod(11.0 * c + 1.3 * i, 299.0));
        }
        grpc::ClientContext ctx;
        v1::QueryResponse resp;
        if (!stub->Query(&ctx, req, &resp).ok()) ++failures;
        for (int i = 0; i < 200; i += 37) {
          const double x = req.x(i), y = req.y(i);
          const bool on_patch = (y > 147 && y < 153 && x > 119 && x < 185) || (x > 239 && x < 265 && y > 119 && y < 129);
          if (!on_patch && std::fabs(resp.height(i) - tools::DemoBaseHeight(x, y)) > 2e-4) ++failures;
        }
      }
    });
  }
  for (auto& t : clients) t.join();
  EXPECT_EQ(failures.load(), 0);
  grpc::ClientContext ctx;
  v1::Stats stats;
  ASSERT_TRUE(stub_->GetStats(&ctx, v1::GetStatsRequest(), &stats).ok());
  EXPECT_EQ(stats.backend(), "cpu");
  EXPECT_EQ(stats.queries(), 80u);
  EXPECT_GT(stats.tile_hits(), stats.tile_misses());
}

TEST_F(ServerTest, HealthServiceSaysServing) {
  // grpc.health.v1.Health/Check with an empty HealthCheckRequest; the response
  // HealthCheckResponse{status: SERVING} is the two bytes 08 01.
  grpc::GenericStub generic(channel_);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::ByteBuffer request, response;
  grpc::Slice empty("");
  request = grpc::ByteBuffer(&empty, 1);
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  generic.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                    [&](grpc::Status s) {
                      std::lock_guard<std::mutex> lock(mu);
                      status = s;
                      done = true;
                      cv.notify_one();
                    });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));
}

TEST(ServerOptions, OnlyLoopbackAddressesAreServed) {
  EXPECT_TRUE(IsLoopbackAddress("127.0.0.1:50051"));
  EXPECT_TRUE(IsLoopbackAddress("127.3.2.1:1"));
  EXPECT_TRUE(IsLoopbackAddress("localhost:9"));
  EXPECT_TRUE(IsLoopbackAddress("[::1]:50051"));
  EXPECT_FALSE(IsLoopbackAddress("0.0.0.0:50051"));
  EXPECT_FALSE(IsLoopbackAddress("[::]:50051"));
  EXPECT_FALSE(IsLoopbackAddress("10.0.0.1:50051"));
  EXPECT_FALSE(IsLoopbackAddress("127.example.com:50051"));
  EXPECT_FALSE(IsLoopbackAddress("127.0.0.256:50051"));
  ServerOptions o;
  o.db_path = "x.sqlite";
  o.listen = "0.0.0.0:50051";
  Status s = o.Validate();
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("loopback"), std::string::npos);
}

TEST(ServerStart, AMissingDatabaseIsAClearError) {
  ServerOptions o;
  o.db_path = "/nonexistent/vtim.sqlite";
  o.listen = "127.0.0.1:0";
  auto s = Server::Start(o);
  EXPECT_EQ(s.status().code(), Status::Code::kNotFound);
  EXPECT_NE(s.status().message().find("/nonexistent/vtim.sqlite"), std::string::npos);
}

}  // namespace
}  // namespace vtim
