#include "io/image_io.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstring>

namespace lodsmith {

namespace {

std::string SniffExtension(const Bytes& b, const std::string& name_hint) {
  if (b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0) return "png";
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return "jpg";
  const size_t dot = name_hint.rfind('.');
  if (dot == std::string::npos) return "";
  std::string ext = name_hint.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

// Width and height from a PNG IHDR or a JPEG SOFn marker, read without any decoder, so that
// a bomb is refused before the decoder allocates anything. Returns false when not found.
bool SniffDimensions(const Bytes& b, uint64_t& w, uint64_t& h) {
  auto be16 = [&](size_t i) { return uint64_t(b[i]) << 8 | b[i + 1]; };
  auto be32 = [&](size_t i) { return be16(i) << 16 | be16(i + 2); };
  if (b.size() >= 24 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0 && std::memcmp(&b[12], "IHDR", 4) == 0) {
    w = be32(16);
    h = be32(20);
    return true;
  }
  if (b.size() >= 4 && b[0] == 0xFF && b[1] == 0xD8) {
    size_t i = 2;
    while (i + 9 < b.size()) {
      if (b[i] != 0xFF) return false;
      const uint8_t marker = b[i + 1];
      if (marker == 0xFF) { ++i; continue; }
      const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
      if (sof) {
        h = be16(i + 5);
        w = be16(i + 7);
        return true;
      }
      if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7)) { i += 2; continue; }
      i += 2 + be16(i + 2);
    }
  }
  return false;
}

// A PNG's chunk list checked before libpng sees it: every chunk must fit in the file (libpng
// allocates a chunk's declared length before reading it: found by fuzz_image, 2 GB for a 199-byte
// file), and the text and ICC chunks are dropped (compressed, so a small file can inflate them
// without bound; lodsmith reads none of them). Other formats come back unchanged.
StatusOr<Bytes> CheckedPng(const Bytes& b, const std::string& name) {
  if (b.size() < 8 || std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) != 0) return b;
  auto be32 = [&](size_t i) { return uint64_t(b[i]) << 24 | uint64_t(b[i + 1]) << 16 | uint64_t(b[i + 2]) << 8 | b[i + 3]; };
  Bytes out(b.begin(), b.begin() + 8);
  out.reserve(b.size());
  for (size_t i = 8;;) {
    if (i + 12 > b.size()) return InvalidArgument("image '" + name + "': truncated PNG (no IEND chunk)");
    const uint64_t len = be32(i);
    const std::string type(reinterpret_cast<const char*>(&b[i + 4]), 4);
    if (len > b.size() - i - 12)
      return InvalidArgument("image '" + name + "': PNG chunk '" + ValidUtf8(type) + "' declares " + std::to_string(len) +
                             " bytes, past the end of the file");
    const bool drop = type == "tEXt" || type == "zTXt" || type == "iTXt" || type == "iCCP";
    if (!drop) out.insert(out.end(), b.begin() + i, b.begin() + i + 12 + len);
    i += 12 + len;
    if (type == "IEND") break;
  }
  return out;
}

Status CheckDimensions(uint64_t w, uint64_t h, const std::string& name, const ImportLimits& limits) {
  if (w > limits.max_image_dimension || h > limits.max_image_dimension || w * h > limits.max_image_pixels)
    return ResourceExhausted("image '" + name + "' declares " + std::to_string(w) + " x " + std::to_string(h) +
                             " pixels, over the limit of " + std::to_string(limits.max_image_dimension) +
                             " per side / " + std::to_string(limits.max_image_pixels) + " in all");
  return Status::Ok();
}

}  // namespace

StatusOr<Image> DecodeImage(const Bytes& file, const std::string& name_hint, const ImportLimits& limits) {
  const std::string ext = SniffExtension(file, name_hint);
  if (ext.empty()) return InvalidArgument("image '" + name_hint + "': unknown image format");
  if (file.empty()) return InvalidArgument("image '" + name_hint + "': empty file");
  if (uint64_t w = 0, h = 0; SniffDimensions(file, w, h)) RETURN_IF_ERROR(CheckDimensions(w, h, name_hint, limits));
  ASSIGN_OR_RETURN(const Bytes bytes, CheckedPng(file, name_hint));
  OIIO::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  const std::string fake_name = "image." + ext;
  std::unique_ptr<OIIO::ImageInput> in;
  try {
    in = OIIO::ImageInput::open(fake_name, nullptr, &proxy);
  } catch (const std::exception& e) {
    return InvalidArgument("image '" + name_hint + "': " + e.what());
  }
  if (!in) {
    std::string err = OIIO::geterror();
    if (err.empty()) err = "cannot decode";
    return InvalidArgument("image '" + name_hint + "': " + err);
  }
  const OIIO::ImageSpec spec = in->spec();
  const uint64_t w = spec.width > 0 ? uint64_t(spec.width) : 0;
  const uint64_t h = spec.height > 0 ? uint64_t(spec.height) : 0;
  if (w == 0 || h == 0 || spec.nchannels <= 0)
    return InvalidArgument("image '" + name_hint + "': empty or malformed header");
  RETURN_IF_ERROR(CheckDimensions(w, h, name_hint, limits));
  if (spec.depth > 1) return Unimplemented("image '" + name_hint + "': volume images are not supported");
  Image image;
  image.name = name_hint;
  image.width = int(w);
  image.height = int(h);
  image.channels = std::min(spec.nchannels, 4);
  image.pixels.resize(w * h * image.channels);
  bool ok = false;
  try {
    ok = in->read_image(0, 0, 0, image.channels, OIIO::TypeDesc::UINT8, image.pixels.data());
  } catch (const std::exception& e) {
    return InvalidArgument("image '" + name_hint + "': " + e.what());
  }
  if (!ok) return InvalidArgument("image '" + name_hint + "': " + in->geterror());
  in->close();
  if (ext == "png" || ext == "jpg") {
    image.mime_type = ext == "png" ? "image/png" : "image/jpeg";
    image.encoded = bytes;
  }
  return image;
}

StatusOr<Bytes> EncodeImage(const Image& image, ImageFormat format, int jpeg_quality) {
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      image.pixels.size() != size_t(image.width) * image.height * image.channels)
    return InvalidArgument("EncodeImage: inconsistent image '" + image.name + "'");
  OIIO::Filesystem::IOVecOutput proxy;
  const char* name = format == ImageFormat::kPng ? "out.png" : "out.jpg";
  auto out = OIIO::ImageOutput::create(name);
  if (!out) return Internal("OpenImageIO has no writer for " + std::string(name));
  // JPEG has no alpha: drop it (and keep gray as gray).
  int channels = image.channels;
  if (format == ImageFormat::kJpeg && (channels == 2 || channels == 4)) channels -= 1;
  OIIO::ImageSpec spec(image.width, image.height, channels, OIIO::TypeDesc::UINT8);
  if (format == ImageFormat::kJpeg) spec.attribute("Compression", "jpeg:" + std::to_string(jpeg_quality));
  void* proxy_ptr = &proxy;
  spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy_ptr);
  if (!out->open(name, spec)) return Internal("image encode: " + out->geterror());
  bool ok;
  if (channels == image.channels) {
    ok = out->write_image(OIIO::TypeDesc::UINT8, image.pixels.data());
  } else {
    std::vector<uint8_t> px(size_t(image.width) * image.height * channels);
    for (size_t i = 0, n = size_t(image.width) * image.height; i < n; ++i)
      for (int c = 0; c < channels; ++c) px[i * channels + c] = image.pixels[i * image.channels + c];
    ok = out->write_image(OIIO::TypeDesc::UINT8, px.data());
  }
  if (!ok) return Internal("image encode: " + out->geterror());
  out->close();
  const auto& buf = proxy.buffer();
  return Bytes(buf.begin(), buf.end());
}

Status EncodeNewImages(Scene* scene, ImageFormat format) {
  for (Image& img : scene->images) {
    if (!img.encoded.empty()) continue;
    ASSIGN_OR_RETURN(img.encoded, EncodeImage(img, format));
    img.mime_type = format == ImageFormat::kJpeg ? "image/jpeg" : "image/png";
  }
  return Status();
}

}  // namespace lodsmith
