// The real server on loopback, through the C++ client and the CLI.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <thread>

#include "cache/precompute.h"
#include "client/dmask_client.h"
#include "index/mask_index.h"
#include "renderer/mask.h"
#include "server/dmask_server.h"
#include "tests/support/test_library.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    library_ = testing::WriteLibrary(dir_ / "library", testing::TablesAndChair());
    BuildCache(/*with_index=*/true);
  }

  void BuildCache(bool with_index) {
    PrecomputeOptions options;
    options.dmask.mask_size = 64;
    auto cache = testing::PrecomputeAndOpen({library_}, cache_path(), options);
    ASSERT_TRUE(cache.ok()) << cache.status();
    if (!with_index) return;
    auto gallery = GalleryFromCache(**cache, 64, 2);
    ASSERT_TRUE(gallery.ok());
    auto index = MaskIndex::Create(std::move(gallery).value(), MaskIndexOptions(), 2);
    ASSERT_TRUE(index.ok());
    ASSERT_TRUE((*index)->Save(DefaultIndexPath(cache_path())).ok());
  }

  std::string cache_path() const { return dir_ / "cache.dmask"; }

  std::unique_ptr<DMaskServer> StartServer(ServerOptions options = ServerOptions()) {
    options.cache_path = cache_path();
    options.listen = "127.0.0.1:0";
    auto server = DMaskServer::Start(options);
    EXPECT_TRUE(server.ok()) << server.status();
    return server.ok() ? std::move(server).value() : nullptr;
  }

  std::unique_ptr<DMaskClient> Connect(const DMaskServer& server, const std::string& token = "") {
    ClientOptions options;
    options.server = "127.0.0.1:" + std::to_string(server.port());
    options.token = token;
    options.deadline_seconds = 20;
    return std::move(DMaskClient::Connect(options)).value();
  }

  // A D-mask of the cache as PNG bytes.
  std::string MaskPng(const std::string& model_id, int view) {
    auto cache = CacheReader::Open(cache_path());
    const uint8_t* packed = *(*cache)->Mask(*(*cache)->Find(model_id), view);
    std::vector<uint8_t> png;
    cv::imencode(".png", UnpackMask(packed, 64), png);
    return std::string(png.begin(), png.end());
  }

  TempDir dir_;
  std::string library_;
};

// Clients retrieving the chair's own D-mask in a loop until Stop(): every
// answer must be the chair.
class RetrieveLoad {
 public:
  RetrieveLoad(const std::function<std::unique_ptr<DMaskClient>()>& connect,
               const std::string& query, int callers) {
    callers_.reserve(static_cast<size_t>(callers));
    for (int t = 0; t < callers; ++t) {
      callers_.emplace_back([this, connect, query] {
        auto client = connect();
        v1::RetrieveRequest retrieve;
        retrieve.mutable_mask()->set_png(query);
        while (!stop_) {
          auto hits = client->Retrieve(retrieve);
          if (!hits.ok() || hits->hits(0).model_id() != "chair/chair.obj") ++failures_;
          ++calls_;
        }
      });
    }
  }
  // Stops the callers; returns the calls that failed or answered wrongly.
  int Stop() {
    stop_ = true;
    for (std::thread& caller : callers_) caller.join();
    return failures_;
  }
  int calls() const { return calls_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> calls_{0}, failures_{0};
  std::vector<std::thread> callers_;
};

TEST_F(ServerTest, EveryRpcAnswers) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);

  auto info = client->GetServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->model_count(), 3);
  EXPECT_EQ(info->mask_size(), 64);
  EXPECT_EQ(info->grid().azimuth_bins(), 9);
  EXPECT_EQ(info->index_path(), DefaultIndexPath(cache_path()));
  ASSERT_EQ(info->categories_size(), 2);
  EXPECT_EQ(info->categories(0), "chair");

  // Pages of two, then the rest; a category filter.
  v1::ListModelsRequest list;
  list.set_page_size(2);
  auto first = client->ListModels(list);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_EQ(first->models_size(), 2);
  ASSERT_FALSE(first->next_page_token().empty());
  list.set_page_token(first->next_page_token());
  auto second = client->ListModels(list);
  ASSERT_TRUE(second.ok());
  ASSERT_EQ(second->models_size(), 1);
  EXPECT_TRUE(second->next_page_token().empty());
  v1::ListModelsRequest tables;
  tables.set_category("table");
  auto table_models = client->ListModels(tables);
  ASSERT_TRUE(table_models.ok());
  EXPECT_EQ(table_models->models_size(), 2);

  auto model = client->GetModel("chair/chair.obj");
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->category(), "chair");
  EXPECT_GT(model->triangles(), 0);

  // All 45 D-masks, packed, are the cache's bytes; chosen bins as PNG.
  v1::GetDMasksRequest dmasks;
  dmasks.set_model_id("chair/chair.obj");
  auto all = client->GetDMasks(dmasks);
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->masks_size(), 45);
  auto cache = CacheReader::Open(cache_path());
  const int64_t chair = *(*cache)->Find("chair/chair.obj");
  EXPECT_EQ(all->masks(13).data(),
            std::string(reinterpret_cast<const char*>(*(*cache)->Mask(chair, 13)), 512));
  v1::Bin* bin = dmasks.add_bins();
  bin->set_azimuth(2);
  bin->set_elevation(1);
  dmasks.set_encoding(v1::PNG);
  auto png = client->GetDMasks(dmasks);
  ASSERT_TRUE(png.ok());
  ASSERT_EQ(png->masks_size(), 1);
  const std::string& data = png->masks(0).data();
  const cv::Mat decoded =
      cv::imdecode(std::vector<uint8_t>(data.begin(), data.end()), cv::IMREAD_GRAYSCALE);
  EXPECT_EQ(cv::countNonZero(decoded != UnpackMask(*(*cache)->Mask(chair, 11), 64)), 0);

  // Retrieve by PNG, by packed bits, and exactly.
  v1::RetrieveRequest retrieve;
  retrieve.mutable_mask()->set_png(MaskPng("chair/chair.obj", 11));
  auto hits = client->Retrieve(retrieve);
  ASSERT_TRUE(hits.ok()) << hits.status();
  ASSERT_GT(hits->hits_size(), 0);
  EXPECT_EQ(hits->hits(0).model_id(), "chair/chair.obj");
  EXPECT_EQ(hits->hits(0).azimuth_bin(), 2);
  EXPECT_NEAR(hits->hits(0).score(), 1.0f, 1e-5);
  ASSERT_GE(hits->models_size(), 1);
  EXPECT_EQ(hits->models(0).model_id(), "chair/chair.obj");
  v1::PackedMask* packed = retrieve.mutable_mask()->mutable_packed();
  packed->set_width(64);
  packed->set_height(64);
  packed->set_bits(reinterpret_cast<const char*>(*(*cache)->Mask(chair, 11)), 512);
  retrieve.set_exact(true);
  retrieve.set_top_k(2);
  auto exact = client->Retrieve(retrieve);
  ASSERT_TRUE(exact.ok()) << exact.status();
  ASSERT_EQ(exact->hits_size(), 2);
  EXPECT_EQ(exact->hits(0).model_id(), "chair/chair.obj");
}

TEST_F(ServerTest, ErrorsHaveTheirCodesAndNameTheField) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  auto expect = [](const absl::Status& status, absl::StatusCode code, const std::string& text) {
    EXPECT_EQ(status.code(), code) << status;
    EXPECT_NE(std::string(status.message()).find(text), std::string::npos) << status;
  };
  expect(client->GetModel("sofa/none.obj").status(), absl::StatusCode::kNotFound, "id:");
  v1::GetDMasksRequest dmasks;
  dmasks.set_model_id("none");
  expect(client->GetDMasks(dmasks).status(), absl::StatusCode::kNotFound, "model_id:");
  dmasks.set_model_id("chair/chair.obj");
  dmasks.add_bins()->set_azimuth(9);
  expect(client->GetDMasks(dmasks).status(), absl::StatusCode::kInvalidArgument,
         "bins[0].azimuth: 9 is outside 0..8");
  dmasks.mutable_bins(0)->set_azimuth(0);
  dmasks.mutable_bins(0)->set_elevation(-1);
  expect(client->GetDMasks(dmasks).status(), absl::StatusCode::kInvalidArgument,
         "bins[0].elevation");
  v1::ListModelsRequest list;
  list.set_page_token("x");
  expect(client->ListModels(list).status(), absl::StatusCode::kInvalidArgument, "page_token");
  list.set_page_token("");
  list.set_category("sofa");
  expect(client->ListModels(list).status(), absl::StatusCode::kInvalidArgument,
         "the cache has: chair, table");

  v1::RetrieveRequest retrieve;
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument, "mask:");
  retrieve.mutable_mask()->set_png("not a png at all");
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument, "mask.png");
  v1::PackedMask* packed = retrieve.mutable_mask()->mutable_packed();
  packed->set_width(10);
  packed->set_height(10);
  packed->set_bits(std::string(3, '\xff'));
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument,
         "mask.packed.bits: 3 bytes");
  packed->set_bits(std::string(13, '\0'));
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument,
         "mask.packed: mask is empty");
  packed->set_width(0);
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument,
         "width and height must be positive");
  packed->set_width(20000);
  packed->set_height(20000);
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kResourceExhausted, "20000x20000");
  retrieve.mutable_mask()->set_png(MaskPng("chair/chair.obj", 0));
  retrieve.set_category("sofa");
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument,
         "category: unknown 'sofa'");
  retrieve.set_category("");
  retrieve.set_top_k(5000);
  expect(client->Retrieve(retrieve).status(), absl::StatusCode::kInvalidArgument, "top_k");
}

TEST_F(ServerTest, RandomBytesInEveryFieldGetAnErrorNotACrash) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  std::mt19937 random(17);
  auto bytes = [&random](size_t size) {
    std::string text(size, '\0');
    for (char& c : text) c = static_cast<char>(random());
    return text;
  };
  for (int trial = 0; trial < 40; ++trial) {
    v1::RetrieveRequest retrieve;
    if (trial % 2 == 0) {
      retrieve.mutable_mask()->set_png(bytes(random() % 200));
    } else {
      v1::PackedMask* packed = retrieve.mutable_mask()->mutable_packed();
      packed->set_width(static_cast<int32_t>(random()));
      packed->set_height(static_cast<int32_t>(random() % 100));
      packed->set_bits(bytes(random() % 100));
    }
    retrieve.set_category(bytes(random() % 8));
    retrieve.set_top_k(static_cast<int32_t>(random()));
    EXPECT_FALSE(client->Retrieve(retrieve).ok());
    v1::GetDMasksRequest dmasks;
    dmasks.set_model_id(bytes(random() % 30));
    dmasks.set_encoding(static_cast<v1::MaskEncoding>(random() % 5));
    EXPECT_FALSE(client->GetDMasks(dmasks).ok());
    v1::ListModelsRequest list;
    list.set_page_token(bytes(random() % 10));
    list.set_page_size(static_cast<int32_t>(random()));
    (void)client->ListModels(list);  // may be valid by chance; must not crash
  }
  EXPECT_TRUE(client->GetServerInfo().ok());  // still serving
}

TEST_F(ServerTest, RenderDMasksRendersAnUploadOrSaysWhyNot) {
  ServerOptions options;
  options.max_upload_bytes = 1 << 20;
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  v1::RenderDMasksRequest request;
  request.set_mesh(*ReadFile(library_ + "/chair/chair.obj"));
  request.set_format("OBJ");
  auto rendered = client->RenderDMasks(request);
  ASSERT_TRUE(rendered.ok()) << rendered.status();
  ASSERT_EQ(rendered->masks_size(), 45);
  EXPECT_EQ(rendered->mask_size(), 64);
  // The same bytes as the cache's D-masks of that mesh.
  auto cache = CacheReader::Open(cache_path());
  const int64_t chair = *(*cache)->Find("chair/chair.obj");
  EXPECT_EQ(rendered->masks(13).data(),
            std::string(reinterpret_cast<const char*>(*(*cache)->Mask(chair, 13)), 512));
  request.mutable_grid()->set_azimuth_bins(4);
  request.mutable_grid()->set_elevation_bins(2);
  request.set_mask_size(32);
  request.set_encoding(v1::PNG);
  auto small = client->RenderDMasks(request);
  ASSERT_TRUE(small.ok()) << small.status();
  EXPECT_EQ(small->masks_size(), 8);

  auto expect = [&](const v1::RenderDMasksRequest& bad, absl::StatusCode code,
                    const std::string& text) {
    const absl::Status status = client->RenderDMasks(bad).status();
    EXPECT_EQ(status.code(), code) << status;
    EXPECT_NE(std::string(status.message()).find(text), std::string::npos) << status;
  };
  v1::RenderDMasksRequest bad = request;
  bad.set_format("exe");
  expect(bad, absl::StatusCode::kInvalidArgument, "format: 'exe'");
  bad = request;
  bad.set_mesh("v 1 2 3\nf 1 9 9\n");
  expect(bad, absl::StatusCode::kInvalidArgument, "mesh:");
  bad = request;
  bad.set_mesh(std::string(2 << 20, 'v'));
  expect(bad, absl::StatusCode::kResourceExhausted, "upload limit");
  bad = request;
  bad.mutable_grid()->set_azimuth_bins(1000);
  expect(bad, absl::StatusCode::kInvalidArgument, "grid:");
  server.reset();

  options.enable_render = false;
  auto locked = StartServer(options);
  ASSERT_NE(locked, nullptr);
  EXPECT_EQ(Connect(*locked)->RenderDMasks(request).status().code(),
            absl::StatusCode::kPermissionDenied);
}

// GET a path from an HTTP server on loopback.
std::string HttpGet(int port, const std::string& path) {
  const int connection = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string reply;
  if (connect(connection, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0) {
    const std::string request = "GET " + path + " HTTP/1.0\r\n\r\n";
    (void)send(connection, request.data(), request.size(), 0);
    char buffer[4096];
    for (ssize_t got; (got = recv(connection, buffer, sizeof(buffer), 0)) > 0;) {
      reply.append(buffer, static_cast<size_t>(got));
    }
  }
  close(connection);
  return reply;
}

TEST_F(ServerTest, MetricsCountCallsByMethodAndCode) {
  ServerOptions options;
  options.metrics_listen = "127.0.0.1:0";
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  ASSERT_GT(server->metrics_port(), 0);
  auto client = Connect(*server);
  ASSERT_TRUE(client->GetModel("chair/chair.obj").ok());
  ASSERT_FALSE(client->GetModel("nothing").ok());
  ASSERT_FALSE(client->GetModel("nothing either").ok());
  const std::string metrics = HttpGet(server->metrics_port(), "/metrics");
  EXPECT_NE(metrics.find("200 OK"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("dmask_requests_total{method=\"GetModel\",code=\"OK\"} 1"),
            std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("dmask_requests_total{method=\"GetModel\",code=\"NOT_FOUND\"} 2"),
            std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("dmask_request_errors_total{method=\"GetModel\"} 2"), std::string::npos);
  EXPECT_NE(metrics.find("dmask_request_seconds_count{method=\"GetModel\"} 3"), std::string::npos);
  EXPECT_NE(metrics.find("dmask_cache_lookups_total{result=\"hit\"} 1"), std::string::npos);
  EXPECT_NE(metrics.find("dmask_cache_lookups_total{result=\"miss\"} 2"), std::string::npos);
  EXPECT_NE(HttpGet(server->metrics_port(), "/other").find("404"), std::string::npos);
}

TEST_F(ServerTest, PrecomputeUpdatesTheServedCacheWhileRetrievesRun) {
  ServerOptions options;
  options.library_roots = {library_};
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  RetrieveLoad load([&] { return Connect(*server); }, MaskPng("chair/chair.obj", 11), 3);
  testing::WriteObj(testing::MakeBox({0.4f, 0.4f, 0.8f}), library_ + "/table/new.obj");
  auto client = Connect(*server);
  v1::PrecomputeRequest request;
  request.add_libraries(library_);
  request.set_wait(true);
  std::vector<v1::PrecomputeProgress> messages;
  auto last = client->Precompute(
      request, [&](const v1::PrecomputeProgress& message) { messages.push_back(message); });
  const int failures = load.Stop();
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_TRUE(last->finished());
  EXPECT_EQ(last->models(), 4);
  EXPECT_EQ(last->rendered(), 1);
  EXPECT_EQ(last->reused(), 3);
  ASSERT_GE(messages.size(), 5u);  // one per model, then the summary
  EXPECT_EQ(messages[0].total(), 4);
  EXPECT_EQ(failures, 0) << load.calls() << " calls";
  auto info = client->GetServerInfo();
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->model_count(), 4);
  EXPECT_EQ(info->cache_content_hash(), last->cache_content_hash());
  EXPECT_TRUE(client->GetModel("table/new.obj").ok());
}

TEST_F(ServerTest, PrecomputeReadsOnlyUnderItsRoots) {
  auto off = StartServer();
  ASSERT_NE(off, nullptr);
  v1::PrecomputeRequest request;
  request.add_libraries(library_);
  EXPECT_EQ(Connect(*off)->Precompute(request, nullptr).status().code(),
            absl::StatusCode::kPermissionDenied);
  off.reset();

  ServerOptions options;
  options.library_roots = {library_ + "/chair"};
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  auto expect = [&](const std::string& path, absl::StatusCode code, const std::string& text) {
    v1::PrecomputeRequest bad;
    bad.add_libraries(path);
    const absl::Status status = client->Precompute(bad, nullptr).status();
    EXPECT_EQ(status.code(), code) << path << ": " << status;
    EXPECT_NE(std::string(status.message()).find(text), std::string::npos) << status;
  };
  expect(library_, absl::StatusCode::kPermissionDenied, "outside the server's library roots");
  expect(library_ + "/chair/../table", absl::StatusCode::kPermissionDenied, "'..'");
  ASSERT_EQ(::symlink((library_ + "/table").c_str(), (library_ + "/chair/escape").c_str()), 0);
  expect(library_ + "/chair/escape", absl::StatusCode::kPermissionDenied, "outside");
  // The root itself now links out of it: refused too.
  expect(library_ + "/chair", absl::StatusCode::kPermissionDenied, "reaches");
  ASSERT_EQ(::unlink((library_ + "/chair/escape").c_str()), 0);
  expect(library_ + "/chair/missing", absl::StatusCode::kNotFound, "no '");
  EXPECT_EQ(client->Precompute(v1::PrecomputeRequest(), nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
  // Inside the root it runs (the cache then holds only the chair).
  v1::PrecomputeRequest good;
  good.add_libraries(library_ + "/chair");
  auto last = client->Precompute(good, nullptr);
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_EQ(last->models(), 1);
}

TEST_F(ServerTest, OversizedMessagesAndPassedDeadlinesGetTheirCodes) {
  ServerOptions options;
  options.max_message_bytes = 64 << 10;
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  v1::RetrieveRequest retrieve;
  retrieve.mutable_mask()->set_png(std::string(100 << 10, 'x'));
  EXPECT_EQ(client->Retrieve(retrieve).status().code(), absl::StatusCode::kResourceExhausted);
  // A deadline that passes during a long call: the caller gets
  // DEADLINE_EXCEEDED, and the server stops the job.
  ServerOptions precompute;
  precompute.library_roots = {library_};
  auto busy = StartServer(precompute);
  ASSERT_NE(busy, nullptr);
  for (int i = 0; i < 4; ++i) {
    testing::WriteObj(testing::MakeBox({0.3f + 0.1f * i, 0.6f, 0.4f}),
                      library_ + "/table/slow" + std::to_string(i) + ".obj");
  }
  ClientOptions hurried;
  hurried.server = "127.0.0.1:" + std::to_string(busy->port());
  hurried.deadline_seconds = 0.02;
  auto rushed = DMaskClient::Connect(hurried);
  ASSERT_TRUE(rushed.ok());
  v1::PrecomputeRequest request;
  request.add_libraries(library_);
  EXPECT_EQ((*rushed)->Precompute(request, nullptr).status().code(),
            absl::StatusCode::kDeadlineExceeded);
  // The cancelled job stopped without touching the cache; the next one (which
  // waits for it) finishes the work, reusing what the first one rendered.
  auto patient = Connect(*busy);
  EXPECT_EQ(patient->GetServerInfo()->model_count(), 3);
  request.set_wait(true);
  auto finished = patient->Precompute(request, nullptr);
  ASSERT_TRUE(finished.ok()) << finished.status();
  EXPECT_EQ(finished->models(), 7);
  EXPECT_EQ(finished->rendered() + finished->reused(), 7);
}

TEST_F(ServerTest, ShutdownLetsACallInFlightFinish) {
  ServerOptions options;
  options.library_roots = {library_};
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  for (int i = 0; i < 4; ++i) {
    testing::WriteObj(testing::MakeBox({0.3f + 0.1f * i, 0.5f, 0.4f}),
                      library_ + "/table/more" + std::to_string(i) + ".obj");
  }
  auto client = Connect(*server);
  v1::PrecomputeRequest request;
  request.add_libraries(library_);
  std::atomic<bool> started{false};
  absl::StatusOr<v1::PrecomputeProgress> last;
  std::thread job([&] {
    last = client->Precompute(request, [&](const v1::PrecomputeProgress&) { started = true; });
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  server->Shutdown(30);  // as SIGTERM does
  job.join();
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_TRUE(last->finished());
  EXPECT_EQ(last->models(), 7);
  // New calls are refused once it has stopped.
  EXPECT_FALSE(Connect(*server)->GetServerInfo().ok());
}

TEST_F(ServerTest, WithoutAnIndexRetrieveNeedsExact) {
  ASSERT_EQ(::unlink(DefaultIndexPath(cache_path()).c_str()), 0);
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  v1::RetrieveRequest retrieve;
  retrieve.mutable_mask()->set_png(MaskPng("table/flat.obj", 7));
  auto refused = client->Retrieve(retrieve);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << refused.status();
  retrieve.set_exact(true);
  auto exact = client->Retrieve(retrieve);
  ASSERT_TRUE(exact.ok()) << exact.status();
  // The PNG is normalized again, which moves a border pixel or two.
  EXPECT_GT(exact->hits(0).score(), 0.95f);
}

TEST_F(ServerTest, WithFineCachesRetrieveRanksItsModelsOnTheirFinerViews) {
  // Finer D-masks of the same library, from two distances.
  std::vector<std::string> fine;
  for (const double distance : {2.5, 6.0}) {
    PrecomputeOptions options;
    options.progress = false;
    options.dmask.grid.azimuth_bins = 36;
    options.dmask.grid.elevation_bins = 10;
    options.dmask.mask_size = 32;
    options.dmask.distance = distance;
    fine.push_back(dir_ / ("fine" + std::to_string(fine.size()) + ".dmask"));
    ASSERT_TRUE(Precompute({library_}, fine.back(), options).ok());
  }
  ServerOptions options;
  options.fine_cache_paths = fine;
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  // The chair's D-mask at azimuth bin 2 of 9 (80°), elevation bin 1 of 5
  // (30°, between two fine views), as PNG and as packed bits.
  v1::RetrieveRequest retrieve;
  retrieve.mutable_mask()->set_png(MaskPng("chair/chair.obj", 11));
  for (const bool packed : {false, true}) {
    if (packed) {
      auto cache = CacheReader::Open(cache_path());
      v1::PackedMask* bits = retrieve.mutable_mask()->mutable_packed();
      bits->set_width(64);
      bits->set_height(64);
      bits->set_bits(
          reinterpret_cast<const char*>(*(*cache)->Mask(*(*cache)->Find("chair/chair.obj"), 11)),
          512);
    }
    auto reply = client->Retrieve(retrieve);
    ASSERT_TRUE(reply.ok()) << reply.status();
    ASSERT_GE(reply->fine_size(), 1) << packed;
    ASSERT_GE(reply->models_size(), reply->fine_size());
    EXPECT_EQ(reply->fine(0).model_id(), "chair/chair.obj");
    EXPECT_EQ(reply->models(0).model_id(), "chair/chair.obj");
    EXPECT_NEAR(reply->fine(0).azimuth_deg(), 80, 10);
    EXPECT_NEAR(reply->fine(0).elevation_deg(), 30, 10);
    EXPECT_GT(reply->fine(0).iou(), 0.8);
    for (int i = 1; i < reply->fine_size(); ++i) {
      EXPECT_GE(reply->fine(i - 1).fit(), reply->fine(i).fit());
    }
  }
  // A fine cache that is not a cache stops the start, by name.
  testing::WriteFile(dir_ / "junk.dmask", "not a cache");
  options.fine_cache_paths = {dir_ / "junk.dmask"};
  options.cache_path = cache_path();
  options.listen = "127.0.0.1:0";
  auto refused = DMaskServer::Start(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("junk.dmask"), std::string::npos) << refused.status();
}

TEST_F(ServerTest, BearerTokensAreCheckedAndAddressesBeyondLoopbackNeedOne) {
  testing::WriteFile(dir_ / "token", "s3cret-token\n");
  ServerOptions options;
  options.token_file = dir_ / "token";
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Connect(*server)->GetServerInfo().status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Connect(*server, "s3cret-tokeN")->GetServerInfo().status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Connect(*server, "s3cret")->GetServerInfo().status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(Connect(*server, "s3cret-token")->GetServerInfo().ok());

  ServerOptions open;
  open.cache_path = cache_path();
  open.listen = "0.0.0.0:0";
  EXPECT_FALSE(open.Check().ok());
  open.insecure = true;
  EXPECT_TRUE(open.Check().ok());
  open.insecure = false;
  open.token_file = dir_ / "token";
  EXPECT_TRUE(open.Check().ok());
  EXPECT_TRUE(IsLoopbackAddress("[::1]:5"));
  EXPECT_TRUE(IsLoopbackAddress("localhost:5"));
  EXPECT_FALSE(IsLoopbackAddress("10.0.0.1:5"));
}

// A CA, a server certificate for 127.0.0.1 and a client certificate, made by
// openssl into `dir`.
void MakeCertificates(const std::string& dir) {
  const std::string script =
      "cd " + dir +
      " && openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=test-ca"
      " -keyout ca.key -out ca.pem"
      " && openssl req -newkey rsa:2048 -nodes -subj /CN=localhost -keyout server.key"
      " -out server.csr"
      " && printf 'subjectAltName=IP:127.0.0.1,DNS:localhost' > san.ext"
      " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2"
      " -extfile san.ext -out server.pem"
      " && openssl req -newkey rsa:2048 -nodes -subj /CN=client -keyout client.key"
      " -out client.csr"
      " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2"
      " -out client.pem";
  std::string output;
  ASSERT_EQ(testing::RunCommand(script, &output), 0) << output;
}

TEST_F(ServerTest, TlsAndClientCertificates) {
  MakeCertificates(dir_.path());
  ServerOptions tls;
  tls.tls_cert_file = dir_ / "server.pem";
  tls.tls_key_file = dir_ / "server.key";
  auto server = StartServer(tls);
  ASSERT_NE(server, nullptr);
  ClientOptions options;
  options.server = "127.0.0.1:" + std::to_string(server->port());
  options.deadline_seconds = 5;
  options.retries = 0;
  auto plain = DMaskClient::Connect(options);
  EXPECT_FALSE((*plain)->GetServerInfo().ok());  // plaintext to a TLS port
  options.tls_ca_file = dir_ / "ca.pem";
  auto verified = DMaskClient::Connect(options);
  ASSERT_TRUE(verified.ok());
  EXPECT_TRUE((*verified)->GetServerInfo().ok()) << (*verified)->GetServerInfo().status();
  server.reset();

  tls.client_ca_file = dir_ / "ca.pem";
  auto mutual = StartServer(tls);
  ASSERT_NE(mutual, nullptr);
  options.server = "127.0.0.1:" + std::to_string(mutual->port());
  auto anonymous = DMaskClient::Connect(options);
  EXPECT_FALSE((*anonymous)->GetServerInfo().ok());  // no client certificate
  options.tls_cert_file = dir_ / "client.pem";
  options.tls_key_file = dir_ / "client.key";
  auto known = DMaskClient::Connect(options);
  ASSERT_TRUE(known.ok());
  EXPECT_TRUE((*known)->GetServerInfo().ok()) << (*known)->GetServerInfo().status();

  ServerOptions open;
  open.cache_path = cache_path();
  open.listen = "0.0.0.0:0";
  open.tls_cert_file = dir_ / "server.pem";
  open.tls_key_file = dir_ / "server.key";
  EXPECT_TRUE(open.Check().ok());  // TLS is enough beyond loopback
  open.tls_key_file.clear();
  EXPECT_FALSE(open.Check().ok());
}

TEST_F(ServerTest, ReloadSwapsTheCacheWhileCallsRunWithNoFailedCall) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  RetrieveLoad load([&] { return Connect(*server); }, MaskPng("chair/chair.obj", 11), 4);
  for (int round = 0; round < 3; ++round) {
    testing::WriteObj(testing::MakeBox({0.5f, 0.5f, 0.2f + 0.1f * round}),
                      library_ + "/table/extra" + std::to_string(round) + ".obj");
    BuildCache(/*with_index=*/true);
    ASSERT_TRUE(server->Reload().ok());
  }
  const int failures = load.Stop();
  EXPECT_GT(load.calls(), 0);
  EXPECT_EQ(failures, 0);
  auto info = Connect(*server)->GetServerInfo();
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->model_count(), 6);
  // A failed reload keeps the old state serving.
  testing::WriteFile(cache_path(), "broken");
  EXPECT_FALSE(server->Reload().ok());
  EXPECT_TRUE(Connect(*server)->GetServerInfo().ok());
}

TEST_F(ServerTest, TheCliServesUntilSigtermThenExitsZero) {
  const std::string out = dir_ / "serve.out", rc = dir_ / "serve.rc", pid = dir_ / "serve.pid";
  std::string output;
  ASSERT_EQ(
      testing::RunCommand("sh -c '" + testing::DmaskBinary() + " serve --cache " + cache_path() +
                              " --listen 127.0.0.1:0 --json --log-level debug --library-root " +
                              library_ + " > " + out + " 2>&1 & echo $! > " + pid +
                              "; wait $!; echo $? > " + rc + "' > /dev/null 2>&1 &",
                          &output),
      0);
  std::string line;
  for (int wait = 0; wait < 200 && line.find("port") == std::string::npos; ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::ifstream(out) >> line;
  }
  ASSERT_NE(line.find("port"), std::string::npos) << line;
  const int port = nlohmann::json::parse(line)["port"];
  const std::string client =
      std::string(DMASK_CLIENT_BINARY) + " --server 127.0.0.1:" + std::to_string(port);
  ASSERT_EQ(testing::RunCommand(client + " info --json", &output), 0) << output;
  EXPECT_EQ(nlohmann::json::parse(output)["model_count"], 3);
  ASSERT_EQ(testing::RunCommand(
                client + " get-dmasks chair/chair.obj --bins 1:1 --out " + dir_ / "masks", &output),
            0)
      << output;
  EXPECT_TRUE(FileExists(dir_ / "masks/azimuth_1_Elevation1.png"));
  EXPECT_EQ(testing::RunCommand(client + " get-model nothing", &output), 1);
  EXPECT_NE(output.find("no model 'nothing'"), std::string::npos) << output;
  ASSERT_EQ(testing::RunCommand("kill -TERM $(cat " + pid + ")", &output), 0) << output;
  std::string status;
  for (int wait = 0; wait < 200 && status.empty(); ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::ifstream(rc) >> status;
  }
  EXPECT_EQ(status, "0");
}

}  // namespace
}  // namespace dmask
