// Material factors brought into glTF's ranges on import, so every LOD written validates.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"

namespace lodsmith {

// Core factors outside glTF's ranges (assimp's FBX reader writes a 3ds Max emission intensity of
// pi into emissiveFactor and a roughness of -2.2; an MTL's Kd can exceed 1; other tools write
// NaN): each is brought into range and named in one warning for material `index`. An emission
// above 1 becomes KHR_materials_emissive_strength (multiplying one the material has; the factor
// scaled into [0, 1], so the light given off is the same); the rest are clamped (NaN: glTF's
// default).
void SanitizeMaterialFactors(Material& material, size_t index, std::vector<std::string>* warnings);

}  // namespace lodsmith
