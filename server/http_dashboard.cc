#include "server/http_dashboard.h"

#include <sys/socket.h>

#include <cerrno>
#include <cstdlib>

#include <google/protobuf/util/json_util.h>
#include <httplib.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "rpc/echo.h"
#include "server/dashboard_assets.h"

namespace e2eaff::server {
namespace {

constexpr size_t kMaxCurvePoints = 100000;
constexpr size_t kDefaultCurvePoints = 2000;

const char* ContentTypeOf(const std::string& path) {
  auto ends = [&](const char* ext) {
    const std::string e(ext);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (path == "/" || ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  return "text/plain; charset=utf-8";
}

void SendJson(httplib::Response& res, int code, const nlohmann::json& body) {
  res.status = code;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(), "application/json");
}

void SendError(httplib::Response& res, int code, const std::string& message) {
  SendJson(res, code, nlohmann::json{{"error", message}});
}

int HttpCodeOf(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kInvalidArgument: return 400;
    case absl::StatusCode::kNotFound: return 404;
    case absl::StatusCode::kUnauthenticated: return 401;
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kUnavailable: return 503;
    default: return 500;
  }
}

nlohmann::json ProtoJson(const google::protobuf::Message& m) {
  google::protobuf::util::JsonPrintOptions opts;
  opts.preserve_proto_field_names = true;
  opts.always_print_primitive_fields = true;
  std::string s;
  if (!google::protobuf::util::MessageToJsonString(m, &s, opts).ok()) return nlohmann::json::object();
  return nlohmann::json::parse(s, nullptr, false);
}

// Constant time in the token's length, so a timing probe learns nothing.
bool SameToken(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

absl::StatusOr<int64_t> IntParam(const httplib::Request& req, const char* name, int64_t fallback, int64_t lo,
                                 int64_t hi) {
  if (!req.has_param(name)) return fallback;
  const std::string v = req.get_param_value(name);
  int64_t out = 0;
  if (!absl::SimpleAtoi(v, &out) || out < lo || out > hi) {
    return absl::InvalidArgumentError(absl::StrCat("parameter ", name, ": '", rpc::EchoForError(v),
                                                   "' is not an integer in [", lo, ", ", hi, "]"));
  }
  return out;
}

}  // namespace

absl::StatusOr<std::pair<std::string, int>> ParseHttpListen(const std::string& listen, const std::string& flag) {
  std::string host = "127.0.0.1", port_text = listen;
  const size_t colon = listen.rfind(':');
  if (colon != std::string::npos) {
    if (colon > 0) host = listen.substr(0, colon);
    port_text = listen.substr(colon + 1);
  }
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = -1;
  if (port_text.empty() || !absl::SimpleAtoi(port_text, &port) || port < 0 || port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(flag, ": '", rpc::EchoForError(listen),
                                                   "' is not HOST:PORT, :PORT or PORT with a port in 0..65535"));
  }
  return std::make_pair(host, port);
}

absl::StatusOr<std::unique_ptr<HttpDashboard>> HttpDashboard::Start(const std::string& listen, std::string token,
                                                                    DashboardSources sources) {
  auto hp = ParseHttpListen(listen, "--http");
  if (!hp.ok()) return hp.status();
  if (!sources.status || !sources.object_map) {
    return absl::InvalidArgumentError("HttpDashboard: the status and object_map sources are required");
  }
  std::unique_ptr<HttpDashboard> d(new HttpDashboard());
  d->host_ = hp->first;
  d->token_ = std::move(token);
  d->src_ = std::move(sources);
  d->http_ = std::make_unique<httplib::Server>();
  d->http_->new_task_queue = [] { return new httplib::ThreadPool(4); };
  // Without httplib's default SO_REUSEPORT: a second server on the port
  // would silently share it (the gRPC side had the same defect).
  d->http_->set_socket_options([](int sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
  });
  d->http_->set_payload_max_length(1 << 16);  // GET only: nothing big is ever sent to us
  d->Route();
  if (hp->second == 0) {
    d->port_ = d->http_->bind_to_any_port(d->host_);
    if (d->port_ <= 0) d->port_ = 0;
  } else if (d->http_->bind_to_port(d->host_, hp->second)) {
    d->port_ = hp->second;
  }
  if (d->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("--http: cannot listen on '", rpc::EchoForError(listen),
                                               "' (port in use, or no such address)"));
  }
  HttpDashboard* raw = d.get();
  d->thread_ = std::thread([raw] { raw->http_->listen_after_bind(); });
  return d;
}

HttpDashboard::~HttpDashboard() {
  if (http_) http_->stop();
  if (thread_.joinable()) thread_.join();
}

void HttpDashboard::Route() {
  httplib::Server& s = *http_;
  // The token guards the run's data (/api, /metrics), not the page's files.
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    const bool guarded = req.path == "/metrics" || req.path == "/api" || req.path.rfind("/api/", 0) == 0;
    if (!guarded || token_.empty()) return httplib::Server::HandlerResponse::Unhandled;
    std::string given = req.get_param_value("token");
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
    if (SameToken(given, token_)) return httplib::Server::HandlerResponse::Unhandled;
    res.set_header("WWW-Authenticate", "Bearer");
    SendError(res, 401, given.empty() ? "this server needs its token: Authorization: Bearer <token> or ?token=<token>"
                                      : "wrong token");
    return httplib::Server::HandlerResponse::Handled;
  });
  for (const DashboardAsset& a : DashboardAssets()) {
    const std::string path = a.path;
    const std::string_view data = a.data;
    s.Get(path, [path, data](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-cache");
      res.set_content(data.data(), data.size(), ContentTypeOf(path));
    });
  }
  s.Get("/api", [](const httplib::Request&, httplib::Response& res) {
    SendJson(res, 200,
             nlohmann::json{{"endpoints",
                             {"/api/status", "/api/curves?from=ITER&fields=a,b&max_points=N", "/api/curves/fields",
                              "/api/objects", "/api/objects/<object_id>/map", "/api/workers", "/api/config",
                              "/metrics"}}});
  });
  s.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
    SendJson(res, 200, ProtoJson(src_.status()));
  });
  s.Get("/api/curves/fields", [this](const httplib::Request&, httplib::Response& res) {
    if (src_.curves == nullptr) return SendError(res, 503, "no training curves in this mode (serving a checkpoint)");
    SendJson(res, 200, nlohmann::json{{"fields", src_.curves->FieldNames()}});
  });
  s.Get("/api/curves", [this](const httplib::Request& req, httplib::Response& res) {
    if (src_.curves == nullptr) return SendError(res, 503, "no training curves in this mode (serving a checkpoint)");
    auto from = IntParam(req, "from", 0, 0, INT64_MAX);
    auto max_points = IntParam(req, "max_points", kDefaultCurvePoints, 2, kMaxCurvePoints);
    for (const auto* st : {&from, &max_points}) {
      if (!st->ok()) return SendError(res, 400, std::string(st->status().message()));
    }
    std::vector<std::string> fields;
    if (req.has_param("fields") && !req.get_param_value("fields").empty()) {
      fields = absl::StrSplit(req.get_param_value("fields"), ',', absl::SkipEmpty());
    }
    auto j = src_.curves->ToJson(*from, fields, static_cast<size_t>(*max_points));
    if (!j.ok()) return SendError(res, HttpCodeOf(j.status().code()), rpc::EchoForError(std::string(j.status().message()), 512));
    SendJson(res, 200, *j);
  });
  s.Get("/api/objects", [this](const httplib::Request&, httplib::Response& res) {
    const nlohmann::json st = ProtoJson(src_.status());
    SendJson(res, 200, nlohmann::json{{"objects", st.value("objects", nlohmann::json::array())},
                                      {"model_version", st.value("model_version", nlohmann::json(0))}});
  });
  s.Get(R"(/api/objects/([^/]+)/map)", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string id = req.matches[1];
    auto m = src_.object_map(id);
    if (!m.ok()) return SendError(res, HttpCodeOf(m.status().code()), std::string(m.status().message()));
    nlohmann::json pts = nlohmann::json::array();
    const auto& v = m->points().values();
    for (int i = 0; i + 2 < v.size(); i += 3) pts.push_back({v[i], v[i + 1], v[i + 2]});
    nlohmann::json out;
    out["object_id"] = m->object_id();
    out["model_version"] = m->model_version();
    out["frame"] = "object, part closed; metres";
    out["points"] = std::move(pts);
    out["scores"] = std::vector<float>(m->scores().begin(), m->scores().end());
    out["target_mask"] = std::vector<float>(m->target_mask().begin(), m->target_mask().end());
    SendJson(res, 200, out);
  });
  s.Get("/api/workers", [this](const httplib::Request&, httplib::Response& res) {
    const nlohmann::json st = ProtoJson(src_.status());
    SendJson(res, 200, nlohmann::json{{"workers", st.value("workers", nlohmann::json::array())},
                                      {"env_steps", st.value("env_steps", nlohmann::json(0))},
                                      {"uptime_seconds", st.value("uptime_seconds", nlohmann::json(0))}});
  });
  s.Get("/api/config", [this](const httplib::Request&, httplib::Response& res) { SendJson(res, 200, src_.config); });
  s.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    if (src_.metrics == nullptr) return SendError(res, 503, "no metrics registry in this mode");
    MetricsSnapshot snap;
    snap.status = src_.status();
    snap.query_queue_depth = src_.query_queue_depth ? src_.query_queue_depth() : 0;
    res.set_content(src_.metrics->Scrape(snap), "text/plain; version=0.0.4; charset=utf-8");
  });
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler's own error
    if (res.status == 404) {
      SendError(res, 404, absl::StrCat("no such path '", rpc::EchoForError(req.path), "' (GET /api lists them)"));
    } else {
      SendError(res, res.status, absl::StrCat("HTTP ", res.status));
    }
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    SendError(res, 500, what);
  });
}

}  // namespace e2eaff::server
