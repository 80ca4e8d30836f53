// The core's options in the option registry (option_registry.h): every LocaliserOptions
// field a front end may set, the AIR preset, and the map-loading switches, under the names
// the node's parameters and the CLI's flags share.
#pragma once

#include <string>

#include "air_hloc/localiser.h"
#include "air_hloc/options/option_registry.h"

namespace air_hloc {

// Binds the localiser's options (and the AIR preset's name, which ResolveAirOptions
// applies) to entries of *registry. Both must outlive the registry.
void RegisterLocaliserOptions(LocaliserOptions* options, std::string* preset,
                              OptionRegistry* registry);

// map_mmap and map_verify_checksum (MapLoadOptions' memory_map and verify_checksum, or a
// front end's own copies of them).
void RegisterMapLoadOptions(bool* memory_map, bool* verify_checksum, OptionRegistry* registry);

// Precedence of AIR's thresholds, one rule for every front end: a gamma_low / gamma_high
// given explicitly wins over the preset, the preset over AirOptions' defaults; and the
// map's calibrated thresholds (air_hloc_calibrate) are used only when none of these was
// given and use_calibrated_thresholds is on, because a user who names thresholds means
// them. False with a message for an unknown preset.
bool ResolveAirOptions(const std::string& preset, bool gamma_low_given, bool gamma_high_given,
                       LocaliserOptions* options, std::string* error);
// The same with what the registry saw given (RegisterLocaliserOptions' entries). Also:
// escalate_on_failure off turns escalate_unverified off too, unless that was given.
bool ResolveAirOptions(const OptionRegistry& registry, const std::string& preset,
                       LocaliserOptions* options, std::string* error);

}  // namespace air_hloc
