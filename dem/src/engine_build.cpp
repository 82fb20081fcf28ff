#include "jamix/dem/engine_build.hpp"

#include "engine_build.h"  // generated: JAMIX_ENGINE_BUILD

namespace jamix::dem {

const char* engine_build() { return JAMIX_ENGINE_BUILD; }

}  // namespace jamix::dem
