// The lodsmith.v1.Lodsmith gRPC service on the callback API: unary calls answer inline, the
// streams are reactors with one write (or read) in flight. Authorization (bearer tokens) is
// checked at the start of every call; the health service is separate and open.
#pragma once

#include <map>
#include <string>

#include "lodsmith/v1/service.grpc.pb.h"
#include "server/jobs.h"

namespace lodsmith::server {

struct ServiceOptions {
  std::map<std::string, std::string> tokens;  // bearer token -> client name; empty: no auth
  uint64_t max_upload_bytes = 512ull << 20;  // also the largest task result
  JobLimits bundle_limits;
};

class Service final : public v1::Lodsmith::CallbackService {
 public:
  Service(ServiceOptions options, JobManager& jobs, BlobStore& blobs, Metrics& metrics)
      : options_(std::move(options)), jobs_(jobs), blobs_(blobs), metrics_(metrics) {}

  grpc::ServerReadReactor<v1::UploadRequest>* Upload(grpc::CallbackServerContext* ctx, v1::UploadResponse* response) override;
  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* ctx, const v1::SubmitJobRequest* request,
                                      v1::SubmitJobResponse* response) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* request) override;
  grpc::ServerWriteReactor<v1::ResultChunk>* GetResult(grpc::CallbackServerContext* ctx, const v1::GetResultRequest* request) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* ctx, const v1::CancelJobRequest* request, v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* request, v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx, const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerWriteReactor<v1::BlobChunk>* GetBlob(grpc::CallbackServerContext* ctx, const v1::GetBlobRequest* request) override;
  grpc::ServerReadReactor<v1::UploadRequest>* PutBlob(grpc::CallbackServerContext* ctx, v1::UploadResponse* response) override;
  grpc::ServerUnaryReactor* ReportTask(grpc::CallbackServerContext* ctx, const v1::TaskReport* request,
                                       v1::TaskReportResponse* response) override;

  // Who is calling (token name, or the peer's address without auth); a non-OK status refuses.
  grpc::Status Authorize(grpc::CallbackServerContext* ctx, std::string* client) const;

  const ServiceOptions& options() const { return options_; }
  JobManager& jobs() { return jobs_; }
  BlobStore& blobs() { return blobs_; }
  Metrics& metrics() { return metrics_; }

 private:
  ServiceOptions options_;
  JobManager& jobs_;
  BlobStore& blobs_;
  Metrics& metrics_;
};

grpc::Status ToGrpc(const Status& st);

}  // namespace lodsmith::server
