// liblodsmith_oiio.so: the only file that includes OpenImageIO (see oiio_codec.h).
#include "io/oiio_codec.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace {

int Fail(int code, const std::string& message, char* error, size_t error_size) {
  if (error_size > 0) {
    const size_t n = std::min(message.size(), error_size - 1);
    std::memcpy(error, message.data(), n);
    error[n] = '\0';
  }
  return code;
}

// OpenImageIO 2.4 (Debian 12) is not thread-safe when opening JPEGs: reading the ICC profile in
// ImageInput::open uses shared state, and two threads opening JPEGs at once can crash in
// decode_icc_profile (OpenImageIO issue #3756; seen here when a server prepared two jobs of a
// JPEG-textured asset at once). Decodes are serialized: a texture decode is milliseconds, once
// per image per job.
std::mutex decode_mutex;

}  // namespace

extern "C" __attribute__((visibility("default"))) int lodsmith_oiio_decode(const uint8_t* data, size_t size,
                                                                          const char* format,
                                                                          LodsmithImageAccept accept, void* context,
                                                                          char* error, size_t error_size) {
  try {
    const std::lock_guard<std::mutex> lock(decode_mutex);
    OIIO::Filesystem::IOMemReader proxy(data, size);
    // glTF images hold straight (unassociated) alpha, as PNG does: without this hint OpenImageIO
    // premultiplies the colour by alpha on read (and divides on write), changing every texel
    // that is not opaque.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    void* proxy_ptr = &proxy;  // with a config, the reader takes its proxy from there
    config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy_ptr);
    // The reader named and no other: given a bare format name, ImageInput::create returns that
    // format's reader unopened. (Given a file name, it opens with the reader its extension names
    // and, when that fails, tries every reader OpenImageIO has, TIFF, PSD, ICO and JPEG 2000
    // among them, each parsing what it finds.)
    std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::create(format);
    if (!in) {
      std::string err = OIIO::geterror();
      return Fail(kLodsmithCodecInternal, "no OpenImageIO reader for " + std::string(format) + (err.empty() ? "" : ": " + err),
                  error, error_size);
    }
    in->set_ioproxy(&proxy);
    OIIO::ImageSpec opened;
    if (!in->open(std::string("image.") + format, opened, config)) {
      std::string err = in->geterror();
      return Fail(kLodsmithCodecBadInput, err.empty() ? "cannot decode" : err, error, error_size);
    }
    const OIIO::ImageSpec spec = in->spec();
    const LodsmithImageHeader header{std::max(spec.width, 0), std::max(spec.height, 0), std::max(spec.depth, 0),
                                     std::clamp(spec.nchannels, 0, 4)};
    uint8_t* pixels = accept(context, &header);
    if (!pixels) return kLodsmithCodecRefused;
    if (!in->read_image(0, 0, 0, header.channels, OIIO::TypeDesc::UINT8, pixels))
      return Fail(kLodsmithCodecBadInput, in->geterror(), error, error_size);
    in->close();
    return kLodsmithCodecOk;
  } catch (const std::exception& e) {
    return Fail(kLodsmithCodecBadInput, e.what(), error, error_size);
  } catch (...) {
    return Fail(kLodsmithCodecInternal, "OpenImageIO threw a non-standard exception", error, error_size);
  }
}

extern "C" __attribute__((visibility("default"))) int lodsmith_oiio_encode(const uint8_t* pixels, int width,
                                                                          int height, int channels,
                                                                          int jpeg_quality, LodsmithBytesSink sink,
                                                                          void* context, char* error,
                                                                          size_t error_size) {
  try {
    OIIO::Filesystem::IOVecOutput proxy;
    const char* name = jpeg_quality > 0 ? "out.jpg" : "out.png";
    auto out = OIIO::ImageOutput::create(name);
    if (!out) return Fail(kLodsmithCodecInternal, std::string("OpenImageIO has no writer for ") + name, error, error_size);
    // JPEG has no alpha: drop it (and keep gray as gray).
    int written = channels;
    if (jpeg_quality > 0 && (channels == 2 || channels == 4)) written -= 1;
    OIIO::ImageSpec spec(width, height, written, OIIO::TypeDesc::UINT8);
    if (jpeg_quality > 0) spec.attribute("Compression", "jpeg:" + std::to_string(jpeg_quality));
    spec.attribute("oiio:UnassociatedAlpha", 1);  // the pixels are straight alpha (see decode)
    void* proxy_ptr = &proxy;
    spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy_ptr);
    if (!out->open(name, spec)) return Fail(kLodsmithCodecInternal, out->geterror(), error, error_size);
    bool ok;
    if (written == channels) {
      ok = out->write_image(OIIO::TypeDesc::UINT8, pixels);
    } else {
      std::vector<uint8_t> px(size_t(width) * height * written);
      for (size_t i = 0, n = size_t(width) * height; i < n; ++i)
        for (int c = 0; c < written; ++c) px[i * written + c] = pixels[i * channels + c];
      ok = out->write_image(OIIO::TypeDesc::UINT8, px.data());
    }
    if (!ok) return Fail(kLodsmithCodecInternal, out->geterror(), error, error_size);
    out->close();
    const auto& buf = proxy.buffer();
    sink(context, buf.data(), buf.size());
    return kLodsmithCodecOk;
  } catch (const std::exception& e) {
    return Fail(kLodsmithCodecInternal, e.what(), error, error_size);
  } catch (...) {
    return Fail(kLodsmithCodecInternal, "OpenImageIO threw a non-standard exception", error, error_size);
  }
}
