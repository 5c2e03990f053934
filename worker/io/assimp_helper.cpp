// lodsmith-assimp: the converter process for the formats lodsmith reads through Open Asset Import
// Library (FBX, COLLADA, 3DS, ...). Assimp is a large parser of many old formats and is not
// written for untrusted input, so it never runs inside lodsmith's own processes: assimp_import.cpp
// starts this program for every such file, and all it can do is print a GLB or an error.
//
//   lodsmith-assimp --root DIR --name FILE [--list] [--max-memory BYTES] [--max-cpu SECONDS]
//                   [--max-file-bytes N] [--max-total-bytes N]
//
// The main file's bytes come on stdin (the caller has read, capped and hashed them). Before it
// reads them, the program caps its own address space and CPU time, so a hostile file can only
// make it fail. Side files (MTL, external COLLADA parts, textures) are read through ConfinedIo:
// relative paths under DIR only, each file and the total capped, nothing opened for writing.
// Textures are embedded into the scene (a Windows path or an absolute one is looked up by its
// file name in DIR, as the DCC tools' exports expect), so the GLB on stdout is self-contained and
// lodsmith's glTF importer checks everything in it as it would any GLB. `--list` prints the side files read
// instead, one per line (what the CLI uploads with the asset). Warnings go to stderr as
// "warning: ...", the reason for a failure as "error: ..." with exit code 1.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <assimp/DefaultLogger.hpp>
#include <assimp/Exporter.hpp>
#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/MemoryIOWrapper.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "io/bundle.h"

namespace fs = std::filesystem;
using lodsmith::AssetBundle;
using lodsmith::Bytes;

namespace {

std::vector<std::string> g_warnings;

void Warn(const std::string& w) {
  if (std::find(g_warnings.begin(), g_warnings.end(), w) == g_warnings.end()) g_warnings.push_back(w);
}

void PrintWarnings() {
  for (const std::string& w : g_warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
}

[[noreturn]] void Fail(const std::string& message) {
  PrintWarnings();
  std::fprintf(stderr, "error: %s\n", message.c_str());
  std::exit(1);
}

// A path as an exporter wrote it, made relative to the asset's folder: backslashes become
// slashes, "./" prefixes go. Absolute paths and drive letters stay absolute (the caller falls
// back to the file name).
std::string NormalizePath(std::string p) {
  std::replace(p.begin(), p.end(), '\\', '/');
  while (p.rfind("./", 0) == 0) p.erase(0, 2);
  if (p.rfind("file://", 0) == 0) p.erase(0, 7);
  return p;
}

std::string AsciiLower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsAbsoluteLike(const std::string& p) {
  return !p.empty() && (p[0] == '/' || (p.size() >= 2 && std::isalpha(static_cast<unsigned char>(p[0])) && p[1] == ':'));
}

// Side files for assimp, from the asset's folder only (AssetBundle's rules and caps). Every file
// read is recorded for --list.
class ConfinedIo : public Assimp::IOSystem {
 public:
  ConfinedIo(const fs::path& root, const lodsmith::ImportLimits& limits, const std::string& main_name, Bytes main)
      : bundle_(root, limits), main_name_(main_name), main_(std::move(main)) {}

  bool Exists(const char* file) const override { return !Resolve(file).empty(); }
  char getOsSeparator() const override { return '/'; }

  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (mode == nullptr || std::strchr(mode, 'w') || std::strchr(mode, 'a') || std::strchr(mode, '+')) return nullptr;
    const std::string rel = Resolve(file);
    if (rel.empty()) return nullptr;
    const Bytes* data = nullptr;
    if (rel == main_name_) {
      data = &main_;
    } else {
      auto it = cache_.find(rel);
      if (it == cache_.end()) {
        auto b = bundle_.Read(rel);
        if (!b.ok()) {
          Warn(b.status().message());
          return nullptr;
        }
        it = cache_.emplace(rel, std::move(*b)).first;
        read_.insert(rel);
      }
      data = &it->second;
    }
    return new Assimp::MemoryIOStream(data->data(), data->size(), false);
  }
  void Close(Assimp::IOStream* stream) override { delete stream; }

  // The bundle path `file` names, or "" when it is outside the folder or missing.
  std::string Resolve(const char* file) const {
    if (file == nullptr) return "";
    std::string p = NormalizePath(file);
    if (p == main_name_) return p;
    if (IsAbsoluteLike(p) || !lodsmith::CheckBundlePath(p).ok()) return "";
    return bundle_.Exists(p) ? p : "";
  }

  // A texture path from a material: as written if it is inside the folder, else its file name in
  // the folder, else the same name in another case (Windows exports).
  std::string FindTexture(const std::string& raw) const {
    if (std::string as_written = Resolve(raw.c_str()); !as_written.empty()) return as_written;
    const std::string p = NormalizePath(raw);
    const std::string base = p.substr(p.find_last_of('/') + 1);
    if (base.empty() || !lodsmith::CheckBundlePath(base).ok()) return "";
    if (bundle_.Exists(base)) return base;
    const std::string lower = AsciiLower(base);
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(bundle_.root(), ec)) {
      const std::string n = e.path().filename().string();
      if (AsciiLower(n) == lower && lodsmith::CheckBundlePath(n).ok() && bundle_.Exists(n)) return n;
    }
    return "";
  }

  lodsmith::StatusOr<Bytes> ReadSide(const std::string& rel) {
    auto b = bundle_.Read(rel);
    if (b.ok()) read_.insert(rel);
    return b;
  }
  const std::set<std::string>& read() const { return read_; }

 private:
  mutable AssetBundle bundle_;
  std::string main_name_;
  Bytes main_;
  std::map<std::string, Bytes> cache_;
  std::set<std::string> read_;
};

// Puts every external texture the materials name into the scene as an embedded, still-encoded
// image ("*N"), so the exported GLB carries it. A texture that cannot be found is dropped with a
// warning naming it; embedded ones are kept.
void EmbedTextures(aiScene* scene, ConfinedIo& io) {
  std::vector<aiTexture*> textures(scene->mTextures, scene->mTextures + scene->mNumTextures);
  std::map<std::string, unsigned> embedded;  // bundle path -> texture index
  for (unsigned m = 0; m < scene->mNumMaterials; ++m) {
    aiMaterial* mat = scene->mMaterials[m];
    for (int type = aiTextureType_NONE + 1; type <= AI_TEXTURE_TYPE_MAX; ++type) {
      const auto tt = static_cast<aiTextureType>(type);
      const unsigned count = mat->GetTextureCount(tt);  // (a dropped one must not shift the rest)
      for (unsigned i = 0; i < count; ++i) {
        aiString path;
        if (mat->Get(AI_MATKEY_TEXTURE(tt, i), path) != AI_SUCCESS) continue;
        const std::string raw = path.C_Str();
        if (!raw.empty() && raw[0] == '*') continue;  // already embedded
        if (scene->GetEmbeddedTexture(raw.c_str()) != nullptr) continue;  // embedded under its file name (FBX)
        const std::string rel = io.FindTexture(raw);
        unsigned index = 0;
        if (auto it = embedded.find(rel); !rel.empty() && it != embedded.end()) {
          index = it->second;
        } else {
          auto bytes = rel.empty() ? lodsmith::StatusOr<Bytes>(lodsmith::NotFound("not in the asset's folder"))
                                   : io.ReadSide(rel);
          if (!bytes.ok()) {
            Warn("texture '" + raw + "' of material '" + std::string(mat->GetName().C_Str()) +
                 "' is dropped: " + (rel.empty() ? std::string("it is not in the asset's folder") : bytes.status().message()));
            mat->RemoveProperty(AI_MATKEY_TEXTURE(tt, i));
            continue;
          }
          auto* tex = new aiTexture();
          tex->mWidth = static_cast<unsigned>(bytes->size());
          tex->mHeight = 0;  // compressed: mWidth bytes of a PNG/JPEG/... file
          tex->pcData = reinterpret_cast<aiTexel*>(new uint8_t[bytes->size()]);
          std::memcpy(tex->pcData, bytes->data(), bytes->size());
          std::string ext = AsciiLower(fs::path(rel).extension().string());
          if (!ext.empty()) ext.erase(0, 1);
          if (ext == "jpeg") ext = "jpg";
          std::snprintf(tex->achFormatHint, sizeof(tex->achFormatHint), "%.8s", ext.c_str());
          tex->mFilename = aiString(rel);
          index = static_cast<unsigned>(textures.size());
          textures.push_back(tex);
          embedded.emplace(rel, index);
        }
        const aiString star(("*" + std::to_string(index)).c_str());
        mat->AddProperty(&star, AI_MATKEY_TEXTURE(tt, i));
      }
    }
  }
  if (textures.size() == scene->mNumTextures) return;
  auto** array = new aiTexture*[textures.size()];
  std::copy(textures.begin(), textures.end(), array);
  delete[] scene->mTextures;  // the array only: its textures moved to `array`
  scene->mTextures = array;
  scene->mNumTextures = static_cast<unsigned>(textures.size());
}

// glTF texture coordinates have two components; assimp keeps up to three.
void TwoComponentUvs(aiScene* scene) {
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    aiMesh* mesh = scene->mMeshes[m];
    for (unsigned c = 0; c < AI_MAX_NUMBER_OF_TEXTURECOORDS; ++c)
      if (mesh->mTextureCoords[c] != nullptr && mesh->mNumUVComponents[c] != 2) {
        if (mesh->mNumUVComponents[c] == 1)
          for (unsigned v = 0; v < mesh->mNumVertices; ++v) mesh->mTextureCoords[c][v].y = 0;
        mesh->mNumUVComponents[c] = 2;
      }
  }
}

uint64_t ParseCount(const char* s, const char* flag) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (errno != 0 || end == s || *end != '\0') Fail(std::string("bad value for ") + flag + ": " + s);
  return v;
}

// Lowers `resource` to `soft` (hard: `soft` + `grace`), never above what the process inherited: a
// converter started inside a limited task (lodsmith-worker --task-memory-mb) keeps that task's
// tighter limit, and an unprivileged process cannot raise a hard limit anyway.
bool Lower(int resource, uint64_t soft, uint64_t grace) {
  rlimit now{};
  if (::getrlimit(resource, &now) != 0) return false;
  rlimit r{};
  r.rlim_max = now.rlim_max == RLIM_INFINITY ? rlim_t(soft + grace) : std::min<rlim_t>(now.rlim_max, rlim_t(soft + grace));
  r.rlim_cur = std::min<rlim_t>(rlim_t(soft), r.rlim_max);
  if (now.rlim_cur != RLIM_INFINITY) r.rlim_cur = std::min(r.rlim_cur, now.rlim_cur);
  return ::setrlimit(resource, &r) == 0;
}

void LimitSelf(uint64_t max_memory, uint64_t max_cpu) {
  rlimit r{};
  r.rlim_cur = r.rlim_max = 0;
  ::setrlimit(RLIMIT_CORE, &r);  // a crash leaves no core file behind
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LODSMITH_ASAN 1
#endif
#endif
#if !defined(__SANITIZE_ADDRESS__) && !defined(LODSMITH_ASAN)
  // (ASan reserves terabytes of shadow address space: the sanitizer build caps CPU time only.)
  if (max_memory > 0 && !Lower(RLIMIT_AS, max_memory, 0)) Fail("cannot limit the converter's memory");
#else
  (void)max_memory;
#endif
  // SIGXCPU first, then SIGKILL 5 s later.
  if (max_cpu > 0 && !Lower(RLIMIT_CPU, max_cpu, 5)) Fail("cannot limit the converter's CPU time");
}

}  // namespace

// In the sanitizer build: what assimp leaks in a process that exits right after is not a finding
// (and LeakSanitizer's exit code would read as a failed conversion); without RLIMIT_AS, a single
// allocation over 8 GiB or a resident size over 8 GiB ends the process (the caller reports a
// crash).
extern "C" const char* __asan_default_options() {
  return "detect_leaks=0:max_allocation_size_mb=8192:hard_rss_limit_mb=8192";
}

int Run(int argc, char** argv) {
  std::string root, name;
  bool list = false;
  uint64_t max_memory = 0, max_cpu = 0;
  lodsmith::ImportLimits limits;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) Fail("missing value for " + a);
      return argv[++i];
    };
    if (a == "--root") root = value();
    else if (a == "--name") name = value();
    else if (a == "--list") list = true;
    else if (a == "--max-memory") max_memory = ParseCount(value(), "--max-memory");
    else if (a == "--max-cpu") max_cpu = ParseCount(value(), "--max-cpu");
    else if (a == "--max-file-bytes") limits.max_file_bytes = ParseCount(value(), "--max-file-bytes");
    else if (a == "--max-total-bytes") limits.max_total_bytes = ParseCount(value(), "--max-total-bytes");
    else Fail("unknown argument " + a);
  }
  if (root.empty() || name.empty()) Fail("usage: lodsmith-assimp --root DIR --name FILE [--list] [limits]");
  LimitSelf(max_memory, max_cpu);

  Bytes main;
  {
    std::vector<uint8_t> chunk(1 << 16);
    for (;;) {
      const ssize_t n = ::read(STDIN_FILENO, chunk.data(), chunk.size());
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) Fail("cannot read the file from stdin");
      if (n == 0) break;
      if (main.size() + size_t(n) > limits.max_file_bytes) Fail("over the file size limit");
      main.insert(main.end(), chunk.begin(), chunk.begin() + n);
    }
  }
  if (main.empty()) Fail("the file is empty");

  Assimp::Importer importer;
  auto* io = new ConfinedIo(root, limits, name, std::move(main));  // owned by the importer
  importer.SetIOHandler(io);
  // Points and lines are not surfaces; the glTF importer would drop them anyway.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // glTF is in metres: an FBX in centimetres (the DCC tools' default) is scaled by its unit. Pivot
  // helper nodes are folded into the nodes' transforms (glTF has no pivots).
  importer.SetPropertyBool(AI_CONFIG_FBX_CONVERT_TO_M, true);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType |
                         aiProcess_ValidateDataStructure;
  const aiScene* imported = importer.ReadFile(name, flags);
  if (imported == nullptr) {
    std::string why = importer.GetErrorString();
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    Fail(why.empty() ? "assimp found no scene in the file" : "assimp cannot read it: " + why);
  }
  if (imported->mNumMeshes == 0) Fail("the file has no triangle meshes");
  aiScene* scene = importer.GetOrphanedScene();
  std::unique_ptr<aiScene> owned(scene);
  EmbedTextures(scene, *io);
  TwoComponentUvs(scene);

  if (list) {
    PrintWarnings();
    for (const std::string& f : io->read()) std::printf("%s\n", f.c_str());
    return 0;
  }
  // The scene's vertices are shared (JoinIdenticalVertices); with the flag that says so, the
  // exporter would expand them to three per triangle first and write them that way.
  scene->mFlags &= ~AI_SCENE_FLAGS_NON_VERBOSE_FORMAT;
  Assimp::Exporter exporter;
  const aiExportDataBlob* blob = exporter.ExportToBlob(scene, "glb2");
  if (blob == nullptr) {
    const std::string why = exporter.GetErrorString();
    Fail("assimp read the file but cannot write its scene as glTF" + (why.empty() ? std::string() : ": " + why));
  }
  if (blob->next != nullptr) Fail("the glTF writer produced more than one file");
  PrintWarnings();
  const auto* p = static_cast<const uint8_t*>(blob->data);
  size_t left = blob->size;
  while (left > 0) {
    const ssize_t n = ::write(STDOUT_FILENO, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return 1;  // the reader went away
    p += n;
    left -= size_t(n);
  }
  return 0;
}

int main(int argc, char** argv) {
  // Assimp's readers throw where they fail to allocate (and it does not catch everything it
  // throws): the reason must reach the caller, not end in std::terminate.
  try {
    return Run(argc, argv);
  } catch (const std::bad_alloc&) {
    Fail("out of memory");
  } catch (const std::exception& e) {
    Fail(std::string("assimp cannot read it: ") + e.what());
  }
}
