#pragma once
// Folders a command writes into (--out, --fill-cache), checked before any
// work: a folder that is a file, lies below a file or cannot be written is
// refused with a plain message (InputError, exit 2) instead of a raw
// filesystem error (exit 5), and before the fill rather than hours after it.
// Used by the run, the kinematic model and the commands that write folders.

#include <string>

namespace jamix::study {

/// Makes `dir` (and its parents) unless it exists, then writes and removes a
/// probe file in it. `option` ("--out", "--fill-cache") names it in messages.
/// Throws InputError saying which folder, why, and what would do.
void require_writable_folder(const std::string& dir, const std::string& option);

}  // namespace jamix::study
