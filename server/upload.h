// The Upload stream's framing, apart from the transport: a header (digest, size), then chunks;
// checked as they arrive (a wrong order, more bytes than declared, a size over the limit) and at
// the end (the size, the digest, an AssetBundle whose paths stay inside it). Nothing is stored
// until everything holds. Pure logic, fuzzed by tests/fuzz/fuzz_request.cpp.
#pragma once

#include <cstdint>
#include <string>

#include "job/job.h"
#include "lodsmith/v1/service.pb.h"

namespace lodsmith::server {

class UploadAssembler {
 public:
  // `bundle`: the bytes must be an AssetBundle (client uploads); false for workers' result blobs.
  UploadAssembler(uint64_t max_bytes, JobLimits bundle_limits, bool bundle = true)
      : max_bytes_(max_bytes), limits_(bundle_limits), bundle_(bundle) {}
  // One message of the stream; a non-OK status ends the upload.
  Status Add(const v1::UploadRequest& request);
  // The client half-closed: the verified bytes (a serialized AssetBundle).
  StatusOr<std::string> Finish();

 private:
  uint64_t max_bytes_;
  JobLimits limits_;
  bool bundle_ = true;
  bool have_header_ = false;
  v1::UploadHeader header_;
  std::string data_;
};

}  // namespace lodsmith::server
