#pragma once
// Reading the pass records a multipass run writes (passes.csv:
// id,color,t_entry,t_exit,x_entry,x_exit,state,first,x_buried,t_buried; runs
// from before the burial columns have the first 8).
#include <string>
#include <vector>

#include "jamix/mapping/samples.hpp"

namespace jamix::mapping {

struct PassFile {
  std::vector<PassRecord> passes;
  std::vector<bool> first;  ///< the grain's first pass (it started inside the fill, not at the surface)
};

/// Throws InputError naming the line and the column for a malformed file.
PassFile read_passes_csv_file(const std::string& path);

}  // namespace jamix::mapping
