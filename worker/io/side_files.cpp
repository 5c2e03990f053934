// ListSideFiles (bundle.h): what an asset's main file references, for packing an upload.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <sstream>

#include "io/assimp_import.h"
#include "io/bundle.h"

namespace lodsmith {

namespace {

// Adds a referenced path (URI or OBJ/MTL file name) relative to `base` (a folder inside the bundle).
Status AddReference(std::string ref, const std::string& base, bool uri, const std::filesystem::path& root,
                    std::vector<std::string>* out) {
  if (ref.empty() || ref.rfind("data:", 0) == 0) return Status();
  if (uri) {
    ASSIGN_OR_RETURN(ref, PercentDecode(ref));
  }
  std::string path = base.empty() ? ref : base + "/" + ref;
  RETURN_IF_ERROR(CheckBundlePath(path).WithContext("reference '" + ref + "'"));
  std::error_code ec;
  if (!std::filesystem::is_regular_file(root / path, ec)) return Status();
  if (std::find(out->begin(), out->end(), path) == out->end()) out->push_back(path);
  return Status();
}

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t')) s.pop_back();
  size_t i = 0;
  while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
  return s.substr(i);
}

}  // namespace

StatusOr<std::vector<std::string>> ListSideFiles(const std::filesystem::path& main_file, const ImportLimits& limits) {
  ASSIGN_OR_RETURN(Bytes bytes, ReadFileCapped(main_file, limits.max_file_bytes));
  const std::filesystem::path root = main_file.parent_path().empty() ? "." : main_file.parent_path();
  std::vector<std::string> out;
  std::string ext = main_file.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (IsAssimpFormat(ext)) return ListAssimpSideFiles(bytes, main_file.filename().string(), root, limits);
  std::string text(bytes.begin(), bytes.end());
  if (bytes.size() >= 20 && std::memcmp(bytes.data(), "glTF", 4) == 0) {
    // GLB: the JSON chunk follows the 12-byte header and the chunk's 8-byte header.
    uint32_t len = 0;
    std::memcpy(&len, bytes.data() + 12, 4);
    text = text.substr(20, std::min<size_t>(len, bytes.size() - 20));
    ext = ".gltf";
  }
  if (ext == ".gltf") {
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return Status();  // the importer names the problem
    for (const char* key : {"buffers", "images"}) {
      auto it = j.find(key);
      if (it == j.end() || !it->is_array()) continue;
      for (const auto& e : *it)
        if (e.is_object() && e.contains("uri") && e["uri"].is_string())
          RETURN_IF_ERROR(AddReference(e["uri"].get<std::string>(), "", true, root, &out));
    }
    return out;
  }
  if (ext != ".obj") return out;
  // OBJ: `mtllib a.mtl b.mtl`; MTL: `map_Kd [options] file` (the file is the last token).
  std::vector<std::string> mtls;
  std::istringstream obj(text);
  for (std::string line; std::getline(obj, line);) {
    line = Trim(line);
    if (line.rfind("mtllib", 0) != 0 || line.size() < 7 || (line[6] != ' ' && line[6] != '\t')) continue;
    std::istringstream names(line.substr(7));
    for (std::string name; names >> name;) {
      const size_t before = out.size();
      RETURN_IF_ERROR(AddReference(name, "", false, root, &out));
      if (out.size() > before) mtls.push_back(out.back());
    }
  }
  for (const std::string& mtl : mtls) {
    ASSIGN_OR_RETURN(Bytes m, ReadFileCapped(root / mtl, limits.max_file_bytes));
    std::istringstream in(std::string(m.begin(), m.end()));
    for (std::string line; std::getline(in, line);) {
      line = Trim(line);
      if (line.rfind("map_", 0) != 0 && line.rfind("bump", 0) != 0 && line.rfind("disp", 0) != 0 &&
          line.rfind("norm", 0) != 0)
        continue;
      const size_t sp = line.find_last_of(" \t");
      if (sp == std::string::npos) continue;
      const std::string base = std::filesystem::path(mtl).parent_path().generic_string();
      RETURN_IF_ERROR(AddReference(line.substr(sp + 1), base, false, root, &out));
    }
  }
  return out;
}

}  // namespace lodsmith
