#include "io/image_io.h"

#include <dlfcn.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <new>
#include <string_view>
#include <system_error>
#include <utility>

#include "io/oiio_codec.h"

namespace lodsmith {

namespace {

// The formats lodsmith decodes, told by their content: glTF's PNG, JPEG and WebP
// (EXT_texture_webp), and the BMP and TGA that OBJ material libraries name (TGA has no magic
// number: it is taken at its name's word). Each goes to its own OpenImageIO reader and to no
// other. Left to itself, OpenImageIO tries every reader it has on bytes its first guess cannot
// open, and its TIFF, PSD, ICO and JPEG 2000 readers parse ICC profiles unchecked (a SEGV in
// decode_icc_profile, found by fuzz_image on a file named .png that was none of these).
constexpr const char* kReadFormats = "PNG, JPEG, WebP, BMP or TGA";

struct SniffedFormat {
  std::string reader;  // OpenImageIO's name for it; empty when lodsmith does not read the format
  std::string what;    // the format a refused file is, when known
};

SniffedFormat SniffFormat(const Bytes& b, const std::string& name_hint) {
  using namespace std::string_view_literals;
  auto starts = [&](std::string_view magic) {
    return b.size() >= magic.size() && std::memcmp(b.data(), magic.data(), magic.size()) == 0;
  };
  if (starts("\x89PNG\r\n\x1a\n"sv)) return {"png", "PNG"};
  if (starts("\xFF\xD8"sv)) return {"jpeg", "JPEG"};
  if (b.size() >= 12 && starts("RIFF"sv) && std::memcmp(&b[8], "WEBP", 4) == 0) return {"webp", "WebP"};
  if (starts("BM"sv)) return {"bmp", "BMP"};
  static const std::pair<std::string_view, const char*> kRefused[] = {
      {"II*\0"sv, "TIFF"}, {"MM\0*"sv, "TIFF"}, {"8BPS"sv, "PSD"}, {"GIF8"sv, "GIF"},
      {"\xABKTX 20\xBB"sv, "KTX2"}, {"\xABKTX 11\xBB"sv, "KTX"}, {"DDS "sv, "DDS"}, {"\x76\x2f\x31\x01"sv, "OpenEXR"},
      {"#?RADIANCE"sv, "Radiance HDR"}, {"#?RGBE"sv, "Radiance HDR"}, {"\0\0\0\x0CjP  "sv, "JPEG 2000"},
      {"\xFF\x4F\xFF\x51"sv, "JPEG 2000"}, {"\0\0\1\0"sv, "ICO"}, {"qoif"sv, "QOI"}};
  for (const auto& [magic, what] : kRefused)
    if (starts(magic)) return {"", what};
  const size_t dot = name_hint.rfind('.');
  std::string ext = dot == std::string::npos ? "" : name_hint.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == "tga" || ext == "targa") return {"tga", "TGA"};
  return {};
}

// Width and height from a PNG IHDR, a JPEG SOFn marker or a WebP's first chunk (VP8X canvas,
// VP8L or VP8 frame header), read without any decoder, so that a bomb is refused before the
// decoder allocates anything. Returns false when not found.
bool SniffDimensions(const Bytes& b, uint64_t& w, uint64_t& h) {
  auto be16 = [&](size_t i) { return uint64_t(b[i]) << 8 | b[i + 1]; };
  auto be32 = [&](size_t i) { return be16(i) << 16 | be16(i + 2); };
  auto le16 = [&](size_t i) { return uint64_t(b[i]) | uint64_t(b[i + 1]) << 8; };
  auto le24 = [&](size_t i) { return le16(i) | uint64_t(b[i + 2]) << 16; };
  if (b.size() >= 30 && std::memcmp(b.data(), "RIFF", 4) == 0 && std::memcmp(&b[8], "WEBP", 4) == 0) {
    if (std::memcmp(&b[12], "VP8X", 4) == 0) {
      w = le24(24) + 1, h = le24(27) + 1;
      return true;
    }
    if (std::memcmp(&b[12], "VP8L", 4) == 0 && b[20] == 0x2f) {
      const uint64_t bits = le16(21) | le16(23) << 16;
      w = (bits & 0x3fff) + 1, h = (bits >> 14 & 0x3fff) + 1;
      return true;
    }
    if (std::memcmp(&b[12], "VP8 ", 4) == 0 && b[23] == 0x9d && b[24] == 0x01 && b[25] == 0x2a) {  // a key frame's start code
      w = le16(26) & 0x3fff, h = le16(28) & 0x3fff;
      return true;
    }
    return false;
  }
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
// file), and the text, ICC and Exif chunks are dropped (compressed, so a small file can inflate
// them without bound, or parsed by OpenImageIO's own Exif and ICC readers, which crash on
// malformed ones; lodsmith reads none of them). Other formats come back unchanged.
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
    const bool drop = type == "tEXt" || type == "zTXt" || type == "iTXt" || type == "iCCP" || type == "eXIf";
    if (!drop) out.insert(out.end(), b.begin() + i, b.begin() + i + 12 + len);
    i += 12 + len;
    if (type == "IEND") break;
  }
  return out;
}

// A JPEG without its metadata segments (APP1 Exif/XMP, APP2 ICC profile, APP13 Photoshop):
// OpenImageIO 2.4 parses them unchecked, and a malformed ICC profile made it read past the
// profile (decode_icc_profile, SEGV: found by fuzz_image); lodsmith uses none of them, and the
// pixels do not depend on them (JFIF's APP0 and Adobe's APP14, which can, stay). Segments are
// walked by their lengths, before the first scan and between scans (a progressive JPEG's), up to
// the end marker; the rest is copied as it is. Other formats come back unchanged.
StatusOr<Bytes> CheckedJpeg(const Bytes& b, const std::string& name) {
  if (b.size() < 4 || b[0] != 0xFF || b[1] != 0xD8) return b;
  Bytes out(b.begin(), b.begin() + 2);
  out.reserve(b.size());
  size_t i = 2;
  while (i < b.size()) {
    // The next marker as libjpeg finds it: bytes before an FF, runs of FFs and FF 00 pairs are
    // skipped ("extraneous bytes before marker"), so a segment behind garbage is still read.
    size_t j = i;
    for (;;) {
      while (j < b.size() && b[j] != 0xFF) ++j;
      size_t k = j;
      while (k < b.size() && b[k] == 0xFF) ++k;
      if (k >= b.size()) {
        j = b.size();
        break;
      }
      if (b[k] == 0x00) {
        j = k + 1;
        continue;
      }
      j = k - 1;  // b[j] is the marker's FF, b[j + 1] its code
      break;
    }
    if (j >= b.size()) break;  // no marker left: the rest goes as it is
    i = j;                     // (skipped bytes dropped: the decoder skips them too)
    const uint8_t marker = b[i + 1];
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length
      out.insert(out.end(), b.begin() + i, b.begin() + i + 2);
      i += 2;
      continue;
    }
    if (marker == 0xD9) break;  // the end: the rest goes as it is
    if (i + 4 > b.size()) return InvalidArgument("image '" + name + "': truncated JPEG (a segment header past the end)");
    const size_t len = size_t(b[i + 2]) << 8 | b[i + 3];
    if (len < 2 || i + 2 + len > b.size()) {
      char hex[3];
      std::snprintf(hex, sizeof hex, "%02X", marker);
      return InvalidArgument("image '" + name + "': JPEG segment 0x" + hex + " declares " + std::to_string(len) +
                             " bytes, past the end of the file");
    }
    const bool metadata = marker == 0xE1 || marker == 0xE2 || marker == 0xED;
    if (!metadata) out.insert(out.end(), b.begin() + i, b.begin() + i + 2 + len);
    i += 2 + len;
    if (marker == 0xDA) {
      // A scan's entropy-coded data, copied up to the next marker: FF 00 (a stuffed FF), FF FF
      // (fill) and RSTn belong to it. A progressive JPEG has more segments between its scans,
      // metadata among them, which libjpeg reads when it decodes and OpenImageIO then parses
      // (found by fuzz_image: an ICC profile after the first scan).
      size_t e = i;
      while (e + 1 < b.size() && !(b[e] == 0xFF && b[e + 1] != 0x00 && b[e + 1] != 0xFF && !(b[e + 1] >= 0xD0 && b[e + 1] <= 0xD7))) ++e;
      if (e + 1 >= b.size()) e = b.size();
      out.insert(out.end(), b.begin() + i, b.begin() + e);
      i = e;
    }
  }
  if (i < b.size()) out.insert(out.end(), b.begin() + i, b.end());
  return out;
}

// A WebP without its metadata chunks (EXIF, XMP, ICCP), which OpenImageIO hands to its own Exif
// and ICC parsers (the ones that crashed on a JPEG's), and whose VP8X flags then say so; every
// chunk must fit in the file. The RIFF size is the kept bytes'. Other formats come back unchanged.
StatusOr<Bytes> CheckedWebp(const Bytes& b, const std::string& name) {
  if (b.size() < 12 || std::memcmp(b.data(), "RIFF", 4) != 0 || std::memcmp(&b[8], "WEBP", 4) != 0) return b;
  auto le32 = [&](size_t i) { return uint64_t(b[i]) | uint64_t(b[i + 1]) << 8 | uint64_t(b[i + 2]) << 16 | uint64_t(b[i + 3]) << 24; };
  // The chunks the RIFF header's size covers (bytes after it are ignored by libwebp, and dropped).
  const size_t riff_end = size_t(std::min<uint64_t>(b.size(), 8 + le32(4)));
  Bytes out(b.begin(), b.begin() + 12);
  out.reserve(b.size());
  for (size_t i = 12; i + 8 <= riff_end;) {
    const uint64_t len = le32(i + 4);
    const std::string type(reinterpret_cast<const char*>(&b[i]), 4);
    if (len > riff_end - i - 8)
      return InvalidArgument("image '" + name + "': WebP chunk '" + ValidUtf8(type) + "' declares " + std::to_string(len) +
                             " bytes, past the end of the file");
    const size_t end = std::min<size_t>(riff_end, i + 8 + len + (len & 1));  // chunks are padded to even sizes
    if (type != "EXIF" && type != "XMP " && type != "ICCP") out.insert(out.end(), b.begin() + i, b.begin() + end);
    i = end;
  }
  if (out.size() >= 21 && std::memcmp(&out[12], "VP8X", 4) == 0) out[20] &= uint8_t(~(0x20 | 0x08 | 0x04));  // ICC, EXIF, XMP
  const uint64_t riff = out.size() - 8;
  for (int k = 0; k < 4; ++k) out[4 + k] = uint8_t(riff >> (8 * k));
  return out;
}

// liblodsmith_oiio.so, loaded once on first use: beside the executable (the build tree, bin/) or
// in ../lib/lodsmith/ from it (an installed layout such as the container's /usr/local).
struct Codec {
  LodsmithOiioDecode decode = nullptr;
  LodsmithOiioEncode encode = nullptr;
  std::string error;  // why the module is not there, when it is not
};

const Codec& LoadCodec() {
  static const Codec codec = [] {
    Codec c;
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec || !exe.is_absolute()) {  // never a relative path: that would load a module from the working folder
      c.error = "image support: cannot find the executable's folder (/proc/self/exe: " + ec.message() + ")";
      return c;
    }
    std::string tried;
    for (const std::filesystem::path& candidate :
         {exe.parent_path() / LODSMITH_OIIO_MODULE, exe.parent_path() / "../lib/lodsmith" / LODSMITH_OIIO_MODULE}) {
      if (!std::filesystem::exists(candidate, ec)) {
        tried += (tried.empty() ? "" : ", ") + candidate.lexically_normal().string();
        continue;
      }
      void* module = dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);  // never closed: it lives as long as the process
      if (!module) {
        c.error = "cannot load " + candidate.string() + ": " + dlerror();
        return c;
      }
      c.decode = reinterpret_cast<LodsmithOiioDecode>(dlsym(module, "lodsmith_oiio_decode"));
      c.encode = reinterpret_cast<LodsmithOiioEncode>(dlsym(module, "lodsmith_oiio_encode"));
      if (!c.decode || !c.encode) c.error = candidate.string() + " lacks the lodsmith_oiio entry points";
      return c;
    }
    c.error = std::string("image support is not installed: no ") + LODSMITH_OIIO_MODULE + " at " + tried;
    return c;
  }();
  return codec;
}

Status CheckDimensions(uint64_t w, uint64_t h, const std::string& name, const ImportLimits& limits) {
  if (w > limits.max_image_dimension || h > limits.max_image_dimension || w * h > limits.max_image_pixels)
    return ResourceExhausted("image '" + name + "' declares " + std::to_string(w) + " x " + std::to_string(h) +
                             " pixels, over the limit of " + std::to_string(limits.max_image_dimension) +
                             " per side / " + std::to_string(limits.max_image_pixels) + " in all");
  return Status::Ok();
}

}  // namespace

Status LoadImageCodec() {
  const Codec& codec = LoadCodec();
  return codec.decode ? Status::Ok() : Internal(codec.error);
}

StatusOr<Image> DecodeImage(const Bytes& file, const std::string& name_hint, const ImportLimits& limits) {
  if (file.empty()) return InvalidArgument("image '" + name_hint + "': empty file");
  const SniffedFormat format = SniffFormat(file, name_hint);
  // A file of a known format lodsmith does not read is Unimplemented (an OBJ's importer skips
  // such a texture with a warning); bytes of no known format are InvalidArgument.
  if (format.reader.empty() && !format.what.empty())
    return Unimplemented("image '" + name_hint + "' is " + format.what + ", not a format lodsmith reads (" + kReadFormats + ")");
  if (format.reader.empty())
    return InvalidArgument("image '" + name_hint + "' is not a format lodsmith reads (" + kReadFormats + ")");
  if (uint64_t w = 0, h = 0; SniffDimensions(file, w, h)) RETURN_IF_ERROR(CheckDimensions(w, h, name_hint, limits));
  ASSIGN_OR_RETURN(const Bytes png, CheckedPng(file, name_hint));
  ASSIGN_OR_RETURN(const Bytes jpeg, CheckedJpeg(png, name_hint));
  ASSIGN_OR_RETURN(const Bytes bytes, CheckedWebp(jpeg, name_hint));
  const Codec& codec = LoadCodec();
  if (!codec.decode) return Internal("image '" + name_hint + "': " + codec.error);
  struct Accept {
    const std::string& name;
    const ImportLimits& limits;
    Image image;
    Status refusal;
  } accept{name_hint, limits, {}, Status::Ok()};
  auto on_header = [](void* context, const LodsmithImageHeader* header) -> uint8_t* {
    Accept& a = *static_cast<Accept*>(context);
    if (header->width <= 0 || header->height <= 0 || header->channels <= 0) {
      a.refusal = InvalidArgument("image '" + a.name + "': empty or malformed header");
      return nullptr;
    }
    a.refusal = CheckDimensions(uint64_t(header->width), uint64_t(header->height), a.name, a.limits);
    if (!a.refusal.ok()) return nullptr;
    if (header->depth > 1) {
      a.refusal = Unimplemented("image '" + a.name + "': volume images are not supported");
      return nullptr;
    }
    a.image.width = header->width;
    a.image.height = header->height;
    a.image.channels = header->channels;
    try {  // nothing is thrown into the module
      a.image.pixels.resize(size_t(header->width) * size_t(header->height) * size_t(header->channels));
    } catch (const std::bad_alloc&) {
      a.refusal = ResourceExhausted("image '" + a.name + "': out of memory for its pixels (std::bad_alloc)");
      return nullptr;
    }
    return a.image.pixels.data();
  };
  char error[512] = "";
  const int result = codec.decode(bytes.data(), bytes.size(), format.reader.c_str(), on_header, &accept, error, sizeof error);
  if (result == kLodsmithCodecRefused) return accept.refusal;
  if (result != kLodsmithCodecOk) return InvalidArgument("image '" + name_hint + "': " + (error[0] ? error : "cannot decode"));
  Image image = std::move(accept.image);
  image.name = name_hint;
  if (format.reader == "png" || format.reader == "jpeg") {
    image.mime_type = "image/" + format.reader;
    image.encoded = bytes;
  }
  return image;
}

StatusOr<Bytes> EncodeImage(const Image& image, ImageFormat format, int jpeg_quality) {
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      image.pixels.size() != size_t(image.width) * image.height * image.channels)
    return InvalidArgument("EncodeImage: inconsistent image '" + image.name + "'");
  const Codec& codec = LoadCodec();
  if (!codec.encode) return Internal("image encode: " + codec.error);
  Bytes file;
  auto sink = [](void* context, const uint8_t* data, size_t size) { static_cast<Bytes*>(context)->assign(data, data + size); };
  char error[512] = "";
  const int quality = format == ImageFormat::kJpeg ? std::clamp(jpeg_quality, 1, 100) : 0;
  if (codec.encode(image.pixels.data(), image.width, image.height, image.channels, quality, sink, &file, error, sizeof error) !=
      kLodsmithCodecOk)
    return Internal(std::string("image encode: ") + error);
  return file;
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
