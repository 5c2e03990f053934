// Image decode/encode through OpenImageIO (in a module loaded on first use), from and to memory.
// The header is read first and its declared size checked against the limits, so a small file
// claiming 65535 x 65535 pixels is refused before any pixel memory is allocated.
#pragma once

#include <string>

#include "core/scene.h"
#include "core/status.h"
#include "io/bundle.h"
#include "io/limits.h"

namespace lodsmith {

// Decodes PNG, JPEG, WebP or BMP, told by the bytes' magic number, or TGA (no magic number) when
// `name_hint` ends in .tga; any other format is refused by name (TIFF, PSD, KTX2, ...), never
// handed to OpenImageIO. Output is 8-bit with 1..4 channels. PNG and JPEG keep their encoded
// bytes in Image::encoded for lossless re-embedding.
StatusOr<Image> DecodeImage(const Bytes& bytes, const std::string& name_hint, const ImportLimits& limits);

// Loads the OpenImageIO module (liblodsmith_oiio.so, oiio_codec.h) if it is not loaded yet;
// DecodeImage and EncodeImage do so on first use. A process that limits its own address space
// calls this first, so the module's ~260 libraries are mapped before the limit and not counted
// against it. Fails with the reason when the module is missing or broken.
Status LoadImageCodec();

enum class ImageFormat { kPng, kJpeg };

// Encodes 8-bit pixels to PNG or JPEG (quality 1..100 for JPEG).
StatusOr<Bytes> EncodeImage(const Image& image, ImageFormat format, int jpeg_quality = 90);

// Encodes every image of the scene that has no encoded bytes yet (a baked atlas; the images an
// asset came with keep theirs) and sets its mime type, so the exporter embeds them as such.
Status EncodeNewImages(Scene* scene, ImageFormat format);

}  // namespace lodsmith
