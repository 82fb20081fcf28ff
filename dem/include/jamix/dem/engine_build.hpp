#pragma once
// The identity of this engine build: 16 hex digits hashing the sources that
// decide how grains move (dem/, the fill) and the compiler and flags that
// built them (dem/engine_build.cmake). The same identity steps the same bits
// on any thread count; another identity may step another realization of a
// chaotic flow (docs/ARCHITECTURE.md, "Determinism").

namespace jamix::dem {

const char* engine_build();

}  // namespace jamix::dem
