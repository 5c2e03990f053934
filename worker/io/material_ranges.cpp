#include "io/material_ranges.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace lodsmith {

void SanitizeMaterialFactors(Material& d, size_t index, std::vector<std::string>* warnings) {
  std::string fixed;
  auto note = [&](const std::string& what, double was, double now) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s%s %g -> %g", fixed.empty() ? "" : ", ", what.c_str(), was, now);
    fixed += buf;
  };
  auto unit = [&](float& v, const std::string& what, float fallback) {
    if (v >= 0 && v <= 1) return;
    const float now = std::isnan(v) ? fallback : std::clamp(v, 0.0f, 1.0f);
    note(what, v, now);
    v = now;
  };
  for (int k = 0; k < 4; ++k) unit(d.base_color_factor[k], "baseColorFactor[" + std::to_string(k) + "]", 1);
  unit(d.metallic_factor, "metallicFactor", 1);
  unit(d.roughness_factor, "roughnessFactor", 1);
  if (d.occlusion.texture >= 0) unit(d.occlusion.scale, "occlusionTexture.strength", 1);
  if (!(d.alpha_cutoff >= 0) || !std::isfinite(d.alpha_cutoff)) {
    note("alphaCutoff", d.alpha_cutoff, 0.5);
    d.alpha_cutoff = 0.5f;
  }
  float brightest = 0;
  for (int k = 0; k < 3; ++k) {
    float& e = d.emissive_factor[k];
    if (!std::isfinite(e) || e < 0) {
      const float now = std::isnan(e) || e < 0 ? 0.0f : 1.0f;
      note("emissiveFactor[" + std::to_string(k) + "]", e, now);
      e = now;
    }
    brightest = std::max(brightest, e);
  }
  if (brightest > 1) {
    auto ext = std::find_if(d.extensions.begin(), d.extensions.end(), [](const auto& e) { return e.first == "KHR_materials_emissive_strength"; });
    double strength = brightest;
    if (ext != d.extensions.end()) {  // checked on import: an object whose emissiveStrength is >= 0
      const nlohmann::json j = nlohmann::json::parse(ext->second, nullptr, false);
      if (j.is_object() && j.contains("emissiveStrength") && j["emissiveStrength"].is_number()) strength *= j["emissiveStrength"].get<double>();
    }
    for (int k = 0; k < 3; ++k) d.emissive_factor[k] /= brightest;
    const std::string text = nlohmann::json{{"emissiveStrength", strength}}.dump();
    if (ext != d.extensions.end()) ext->second = text;
    else d.extensions.emplace_back("KHR_materials_emissive_strength", text);
    std::sort(d.extensions.begin(), d.extensions.end());
    char buf[120];
    std::snprintf(buf, sizeof buf, "%semissiveFactor above 1 (%g): KHR_materials_emissive_strength %g", fixed.empty() ? "" : ", ", brightest, strength);
    fixed += buf;
  }
  if (!fixed.empty() && warnings)
    warnings->push_back("material " + std::to_string(index) + " ('" + d.name + "'): out of glTF's range: " + fixed);
}

}  // namespace lodsmith
