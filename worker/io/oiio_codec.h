// The C interface of liblodsmith_oiio.so, the module that holds all of lodsmith's OpenImageIO
// use. image_io.cpp loads it on the first image it decodes or encodes: OpenImageIO links about
// 260 shared libraries (FFmpeg, OpenCV, OpenEXR, ...), and resolving their symbols cost every
// lodsmith process 0.3-0.4 s at start-up, images or not (docs/NOTES.md, Decisions, session 17).
// A C interface, so no C++ object or exception crosses the module boundary.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" {

struct LodsmithImageHeader {
  int width, height, depth;
  int channels;  // the file's channel count, clamped to 4: what the decoder will write
};

// Returns the buffer for width * height * channels 8-bit values, or nullptr to refuse the image
// (the caller keeps its own reason).
typedef uint8_t* (*LodsmithImageAccept)(void* context, const LodsmithImageHeader* header);
typedef void (*LodsmithBytesSink)(void* context, const uint8_t* data, size_t size);

enum LodsmithCodecResult { kLodsmithCodecOk = 0, kLodsmithCodecBadInput = 1, kLodsmithCodecRefused = 2, kLodsmithCodecInternal = 3 };

// Decodes `size` bytes with OpenImageIO's reader for `format` ("png", "jpeg", "webp", "bmp",
// "tga") and no other. On kBadInput or kInternal, `error` (capacity error_size) holds the reason.
int lodsmith_oiio_decode(const uint8_t* data, size_t size, const char* format, LodsmithImageAccept accept,
                         void* context, char* error, size_t error_size);
typedef decltype(&lodsmith_oiio_decode) LodsmithOiioDecode;

// Encodes 8-bit pixels (1..4 channels) as PNG (jpeg_quality 0) or JPEG (quality 1..100, alpha
// dropped) and hands the file to `sink`.
int lodsmith_oiio_encode(const uint8_t* pixels, int width, int height, int channels, int jpeg_quality,
                         LodsmithBytesSink sink, void* context, char* error, size_t error_size);
typedef decltype(&lodsmith_oiio_encode) LodsmithOiioEncode;

}  // extern "C"
