// libFuzzer harness for what the server validates from a client before any pipeline work:
// the Upload stream's framing (a sequence of UploadRequest messages), the AssetBundle inside it,
// and the SubmitJob spec (binary proto and the proto3 JSON the CLI's --spec reads).
// Input: length-prefixed records; record 0 goes to the spec checks, every record is also
// offered to the upload assembler as one UploadRequest.
#include <google/protobuf/util/json_util.h>

#include <cstdint>
#include <cstring>
#include <string>

#include "job/job.h"
#include "server/upload.h"

using namespace lodsmith;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  // The spec, as SubmitJob receives it and as JSON.
  v1::SubmitJobRequest req;
  if (req.ParseFromString(all)) {
    v1::SweepSpec spec = req.spec();
    ApplySpecDefaults(&spec);
    if (ValidateSpec(spec).ok()) (void)CountSettings(spec);
  }
  v1::SweepSpec json_spec;
  if (google::protobuf::util::JsonStringToMessage(all, &json_spec).ok()) {
    ApplySpecDefaults(&json_spec);
    (void)ValidateSpec(json_spec);
  }
  // The bundle check on the raw bytes.
  JobLimits limits;
  limits.max_file_bytes = 1 << 20;
  (void)ParseBundle(all, limits);
  // Upload framing: records of [u16 length][UploadRequest bytes].
  server::UploadAssembler upload(1 << 20, limits);
  size_t off = 0;
  bool ok = true;
  while (ok && off + 2 <= size) {
    uint16_t n;
    std::memcpy(&n, data + off, 2);
    off += 2;
    n = uint16_t(std::min<size_t>(n, size - off));
    v1::UploadRequest r;
    if (r.ParseFromArray(data + off, n)) ok = upload.Add(r).ok();
    off += n;
  }
  if (ok) (void)upload.Finish();
  return 0;
}
