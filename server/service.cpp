#include "server/service.h"

#include "server/upload.h"

#include <openssl/crypto.h>
#include <spdlog/spdlog.h>

#include <deque>
#include <mutex>

namespace lodsmith::server {

namespace {
// SubmitJob's trailing metadata on a refusal for the moment (service.proto): ask again after this
// many milliseconds. Clients back off from there.
constexpr char kRetryAfterMetadata[] = "lodsmith-retry-after-ms";
constexpr int kBusyRetryAfterMs = 1000;
}  // namespace

grpc::Status ToGrpc(const Status& st) {
  using G = grpc::StatusCode;
  G code = G::UNKNOWN;
  switch (st.code()) {
    case StatusCode::kOk: return grpc::Status::OK;
    case StatusCode::kInvalidArgument: code = G::INVALID_ARGUMENT; break;
    case StatusCode::kNotFound: code = G::NOT_FOUND; break;
    case StatusCode::kOutOfRange: code = G::OUT_OF_RANGE; break;
    case StatusCode::kResourceExhausted: code = G::RESOURCE_EXHAUSTED; break;
    case StatusCode::kUnimplemented: code = G::UNIMPLEMENTED; break;
    case StatusCode::kCancelled: code = G::UNAVAILABLE; break;  // the server is shutting down
    case StatusCode::kPermissionDenied: code = G::PERMISSION_DENIED; break;
    case StatusCode::kInternal: code = G::INTERNAL; break;
    case StatusCode::kIoError: code = G::INTERNAL; break;
  }
  return grpc::Status(code, st.message());
}

grpc::Status Service::Authorize(grpc::CallbackServerContext* ctx, std::string* client) const {
  if (options_.tokens.empty()) {
    std::string peer = ctx->peer();  // "ipv4:127.0.0.1:5555", "ipv6:[::1]:5555", "unix:..."
    const size_t colon = peer.rfind(':');
    if (peer.rfind("ipv", 0) == 0 && colon != std::string::npos && colon > 5) peer = peer.substr(0, colon);
    *client = peer;
    return grpc::Status::OK;
  }
  const auto& md = ctx->client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "missing 'authorization: Bearer <token>' metadata");
  const std::string value(it->second.data(), it->second.size());
  const std::string prefix = "Bearer ";
  if (value.rfind(prefix, 0) != 0) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "authorization is not a bearer token");
  const std::string token = value.substr(prefix.size());
  for (const auto& [known, name] : options_.tokens)  // constant-time comparison per token
    if (known.size() == token.size() && CRYPTO_memcmp(known.data(), token.data(), token.size()) == 0) {
      *client = name;
      return grpc::Status::OK;
    }
  return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "unknown bearer token");
}

namespace {

grpc::ServerUnaryReactor* Answer(grpc::CallbackServerContext* ctx, const grpc::Status& st) {
  grpc::ServerUnaryReactor* r = ctx->DefaultReactor();
  r->Finish(st);
  return r;
}

// Upload: header, then chunks (framing checked by UploadAssembler); stored when the client
// half-closes and everything holds.
class UploadReactor : public grpc::ServerReadReactor<v1::UploadRequest> {
 public:
  UploadReactor(Service& s, v1::UploadResponse* response, bool bundle = true)
      : s_(s), response_(response), assembler_(s.options().max_upload_bytes, s.options().bundle_limits, bundle) {}
  void Begin(const grpc::Status& auth) {
    if (!auth.ok()) return Finish(auth);
    StartRead(&request_);
  }
  void OnReadDone(bool ok) override {
    if (!ok) return Complete();
    if (Status st = assembler_.Add(request_); !st.ok()) return Fail(st);
    StartRead(&request_);
  }
  void OnDone() override { delete this; }

 private:
  void Fail(const Status& st) {
    spdlog::warn("{}", st.message());
    assembler_ = UploadAssembler(0, {});  // free what was received
    Finish(ToGrpc(st));
  }
  void Complete() {
    StatusOr<std::string> bytes = assembler_.Finish();
    if (!bytes.ok()) return Fail(bytes.status());
    bool existed = false;
    StatusOr<std::string> stored = s_.blobs().Put(*bytes, &existed);
    if (!stored.ok()) return Fail(stored.status().WithContext("upload"));
    response_->set_sha256(*stored);
    response_->set_size(bytes->size());
    response_->set_already_stored(existed);
    s_.metrics().uploads++;
    s_.metrics().upload_bytes += bytes->size();
    spdlog::info("upload {} ({} bytes){}", *stored, bytes->size(), existed ? ", already stored" : "");
    Finish(grpc::Status::OK);
  }

  Service& s_;
  v1::UploadResponse* response_;
  v1::UploadRequest request_;
  UploadAssembler assembler_;
};

bool IsTerminalEvent(const v1::JobEvent& e) { return e.has_finished() || e.has_failed() || e.has_cancelled(); }

// WatchJob: stored events after the client's sequence, then live ones; one write in flight.
// Notifications reach the reactor through a Link the subscription shares: OnDone unhooks it, so
// a late notification never touches a deleted reactor. The link's mutex is recursive because
// gRPC may run OnDone inline from Finish.
class WatchReactor : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(Service& s, std::string job, uint64_t after) : s_(s), job_(std::move(job)), last_(after), link_(std::make_shared<Link>()) {
    link_->reactor = this;
  }
  void Begin(const grpc::Status& auth) {
    if (!auth.ok()) return Finish(auth);
    StatusOr<v1::Job> job = s_.jobs().Get(job_);
    if (!job.ok()) return Finish(ToGrpc(job.status()));
    std::shared_ptr<Link> link = link_;
    token_ = s_.jobs().Subscribe(job_, [link] {
      std::lock_guard<std::recursive_mutex> lock(link->m);
      if (link->reactor) link->reactor->Pump();
    });
    subscribed_ = true;
    std::lock_guard<std::recursive_mutex> lock(link->m);
    Pump();
  }
  void OnWriteDone(bool ok) override {
    std::shared_ptr<Link> link = link_;
    std::lock_guard<std::recursive_mutex> lock(link->m);
    writing_ = false;
    if (!ok) return Close(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    last_ = pending_.front().sequence();
    const bool terminal = IsTerminalEvent(pending_.front());
    pending_.pop_front();
    if (terminal) return Close(grpc::Status::OK);
    Pump();
  }
  void OnCancel() override {
    std::shared_ptr<Link> link = link_;
    std::lock_guard<std::recursive_mutex> lock(link->m);
    cancelled_ = true;
    if (!writing_) Close(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled"));
  }
  void OnDone() override {
    if (subscribed_) s_.jobs().Unsubscribe(token_);
    {
      std::lock_guard<std::recursive_mutex> lock(link_->m);
      link_->reactor = nullptr;
    }
    delete this;
  }

 private:
  struct Link {
    std::recursive_mutex m;
    WatchReactor* reactor = nullptr;
  };
  // With link_->m held. After Close nothing may touch `this` (OnDone may have run).
  void Pump() {
    if (writing_ || finished_) return;
    if (cancelled_) return Close(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled"));
    if (pending_.empty()) {
      StatusOr<std::vector<v1::JobEvent>> events = s_.jobs().Events(job_, last_, 64);
      if (!events.ok()) return Close(ToGrpc(events.status()));
      for (v1::JobEvent& e : *events) pending_.push_back(std::move(e));
    }
    if (pending_.empty()) return;  // wait for the next notification
    writing_ = true;
    StartWrite(&pending_.front());
  }
  void Close(const grpc::Status& st) {
    if (finished_) return;
    finished_ = true;
    Finish(st);
  }

  Service& s_;
  const std::string job_;
  uint64_t last_;
  std::shared_ptr<Link> link_;
  std::deque<v1::JobEvent> pending_;
  bool writing_ = false, finished_ = false, cancelled_ = false, subscribed_ = false;
  uint64_t token_ = 0;
};

// GetResult: each file in 1 MiB chunks; one write in flight.
class ResultReactor : public grpc::ServerWriteReactor<v1::ResultChunk> {
 public:
  explicit ResultReactor(Service& s) : s_(s) {}
  void Begin(const grpc::Status& auth, const v1::GetResultRequest& request) {
    if (!auth.ok()) return Finish(auth);
    StatusOr<v1::Job> job = s_.jobs().Get(request.job_id());
    if (!job.ok()) return Finish(ToGrpc(job.status()));
    if (job->state() != v1::SUCCEEDED)
      return Finish(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                 "job " + request.job_id() + " is " + v1::JobState_Name(job->state()) + ", not SUCCEEDED"));
    for (const v1::ResultFile& f : job->files())
      if (request.files().empty() || std::find(request.files().begin(), request.files().end(), f.name()) != request.files().end())
        files_.push_back(f);
    for (const std::string& want : request.files())
      if (std::none_of(files_.begin(), files_.end(), [&](const v1::ResultFile& f) { return f.name() == want; }))
        return Finish(grpc::Status(grpc::StatusCode::NOT_FOUND, "job " + request.job_id() + " has no result file '" + want + "'"));
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) return Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    constexpr size_t kChunk = 1u << 20;
    while (file_ < files_.size() && loaded_ && offset_ >= data_.size() && sent_last_) {
      ++file_, loaded_ = false, offset_ = 0, sent_last_ = false;
    }
    if (file_ >= files_.size()) return Finish(grpc::Status::OK);
    const v1::ResultFile& f = files_[file_];
    if (!loaded_) {
      StatusOr<std::string> bytes = s_.blobs().Get(f.sha256());
      if (!bytes.ok()) return Finish(ToGrpc(bytes.status().WithContext(f.name())));
      data_ = std::move(*bytes);
      loaded_ = true;
    }
    chunk_.Clear();
    if (offset_ == 0) {
      chunk_.set_name(f.name());
      chunk_.set_size(f.size());
      chunk_.set_sha256(f.sha256());
    }
    const size_t n = std::min(kChunk, data_.size() - offset_);
    chunk_.set_offset(offset_);
    chunk_.set_data(data_.substr(offset_, n));
    offset_ += n;
    sent_last_ = offset_ >= data_.size();
    chunk_.set_last(sent_last_);
    StartWrite(&chunk_);
  }

  Service& s_;
  std::vector<v1::ResultFile> files_;
  size_t file_ = 0, offset_ = 0;
  bool loaded_ = false, sent_last_ = false;
  std::string data_;
  v1::ResultChunk chunk_;
};

// GetBlob: a stored blob (a worker's input) in 1 MiB chunks; one write in flight.
class BlobReactor : public grpc::ServerWriteReactor<v1::BlobChunk> {
 public:
  explicit BlobReactor(Service& s) : s_(s) {}
  void Begin(const grpc::Status& auth, const std::string& digest) {
    if (!auth.ok()) return Finish(auth);
    StatusOr<std::string> bytes = s_.blobs().Get(digest);
    if (!bytes.ok()) return Finish(ToGrpc(bytes.status()));
    data_ = std::move(*bytes);
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) return Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    if (offset_ >= data_.size() && sent_) return Finish(grpc::Status::OK);
    chunk_.Clear();
    if (!sent_) chunk_.set_size(data_.size());
    const size_t n = std::min<size_t>(1u << 20, data_.size() - offset_);
    chunk_.set_data(data_.substr(offset_, n));
    offset_ += n;
    sent_ = true;
    StartWrite(&chunk_);
  }
  Service& s_;
  std::string data_;
  size_t offset_ = 0;
  bool sent_ = false;
  v1::BlobChunk chunk_;
};

}  // namespace

grpc::ServerWriteReactor<v1::BlobChunk>* Service::GetBlob(grpc::CallbackServerContext* ctx, const v1::GetBlobRequest* request) {
  std::string client;
  auto* r = new BlobReactor(*this);
  r->Begin(Authorize(ctx, &client), request->sha256());
  return r;
}

grpc::ServerReadReactor<v1::UploadRequest>* Service::PutBlob(grpc::CallbackServerContext* ctx, v1::UploadResponse* response) {
  std::string client;
  auto* r = new UploadReactor(*this, response, /*bundle=*/false);
  r->Begin(Authorize(ctx, &client));
  return r;
}

grpc::ServerUnaryReactor* Service::ReportTask(grpc::CallbackServerContext* ctx, const v1::TaskReport* request,
                                              v1::TaskReportResponse* response) {
  std::string client;
  if (grpc::Status a = Authorize(ctx, &client); !a.ok()) return Answer(ctx, a);
  StatusOr<v1::TaskReportResponse> r = jobs_.Report(*request);
  if (!r.ok()) return Answer(ctx, ToGrpc(r.status()));
  *response = *r;
  return Answer(ctx, grpc::Status::OK);
}

grpc::ServerReadReactor<v1::UploadRequest>* Service::Upload(grpc::CallbackServerContext* ctx, v1::UploadResponse* response) {
  std::string client;
  auto* r = new UploadReactor(*this, response);
  r->Begin(Authorize(ctx, &client));
  return r;
}

grpc::ServerUnaryReactor* Service::SubmitJob(grpc::CallbackServerContext* ctx, const v1::SubmitJobRequest* request,
                                             v1::SubmitJobResponse* response) {
  std::string client;
  if (grpc::Status a = Authorize(ctx, &client); !a.ok()) return Answer(ctx, a);
  bool busy = false;
  StatusOr<v1::SubmitJobResponse> r = jobs_.Submit(*request, client, &busy);
  if (!r.ok()) {
    metrics_.jobs_rejected++;
    // A refusal for the moment (queue full, the client's job limit) says when to ask again; one
    // for the spec itself (over this server's limits) has no such hint and will not change.
    if (busy) ctx->AddTrailingMetadata(kRetryAfterMetadata, std::to_string(kBusyRetryAfterMs));
    return Answer(ctx, ToGrpc(r.status()));
  }
  metrics_.jobs_submitted++;
  *response = *r;
  return Answer(ctx, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::JobEvent>* Service::WatchJob(grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* request) {
  std::string client;
  auto* r = new WatchReactor(*this, request->job_id(), request->after_sequence());
  r->Begin(Authorize(ctx, &client));
  return r;
}

grpc::ServerWriteReactor<v1::ResultChunk>* Service::GetResult(grpc::CallbackServerContext* ctx, const v1::GetResultRequest* request) {
  std::string client;
  auto* r = new ResultReactor(*this);
  r->Begin(Authorize(ctx, &client), *request);
  return r;
}

grpc::ServerUnaryReactor* Service::CancelJob(grpc::CallbackServerContext* ctx, const v1::CancelJobRequest* request, v1::Job* response) {
  std::string client;
  if (grpc::Status a = Authorize(ctx, &client); !a.ok()) return Answer(ctx, a);
  StatusOr<v1::Job> j = jobs_.Cancel(request->job_id());
  if (!j.ok()) return Answer(ctx, ToGrpc(j.status()));
  *response = *j;
  return Answer(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* Service::GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* request, v1::Job* response) {
  std::string client;
  if (grpc::Status a = Authorize(ctx, &client); !a.ok()) return Answer(ctx, a);
  StatusOr<v1::Job> j = jobs_.Get(request->job_id());
  if (!j.ok()) return Answer(ctx, ToGrpc(j.status()));
  *response = *j;
  return Answer(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* Service::ListJobs(grpc::CallbackServerContext* ctx, const v1::ListJobsRequest* request,
                                            v1::ListJobsResponse* response) {
  std::string client;
  if (grpc::Status a = Authorize(ctx, &client); !a.ok()) return Answer(ctx, a);
  StatusOr<std::vector<v1::Job>> jobs = jobs_.List(request->limit(), request->state());
  if (!jobs.ok()) return Answer(ctx, ToGrpc(jobs.status()));
  for (v1::Job& j : *jobs) *response->add_jobs() = std::move(j);
  return Answer(ctx, grpc::Status::OK);
}

}  // namespace lodsmith::server
