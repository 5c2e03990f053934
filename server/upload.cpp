#include "server/upload.h"

#include "server/cas.h"

namespace lodsmith::server {

Status UploadAssembler::Add(const v1::UploadRequest& request) {
  if (request.has_header()) {
    if (have_header_) return InvalidArgument("upload: a second header");
    header_ = request.header();
    have_header_ = true;
    if (!BlobStore::IsDigest(header_.sha256()))
      return InvalidArgument("upload: header sha256 '" + header_.sha256().substr(0, 80) + "' is not 64 lowercase hex digits");
    if (header_.size() > max_bytes_)
      return ResourceExhausted("upload: " + std::to_string(header_.size()) + " bytes is over this server's limit of " +
                               std::to_string(max_bytes_));
    data_.reserve(size_t(std::min<uint64_t>(header_.size(), 16u << 20)));  // never the declared size up front
    return Status();
  }
  if (!have_header_) return InvalidArgument("upload: the first message must be the header");
  const std::string& chunk = request.chunk();
  if (data_.size() + chunk.size() > header_.size())
    return InvalidArgument("upload: more bytes than the header's size of " + std::to_string(header_.size()));
  data_.append(chunk);
  return Status();
}

StatusOr<std::string> UploadAssembler::Finish() {
  if (!have_header_) return InvalidArgument("upload: no header");
  if (data_.size() != header_.size())
    return InvalidArgument("upload: " + std::to_string(data_.size()) + " bytes received, the header said " + std::to_string(header_.size()));
  const std::string digest = Sha256Hex(data_);
  if (digest != header_.sha256()) return InvalidArgument("upload: the bytes' SHA-256 is " + digest + ", the header said " + header_.sha256());
  if (bundle_) RETURN_IF_ERROR(ParseBundle(data_, limits_).status().WithContext("upload"));
  return std::move(data_);
}

}  // namespace lodsmith::server
