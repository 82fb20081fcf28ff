// Module identity, printed by `jamix --version` so a user can tell which
// modules a binary was built with.
namespace jamix::arches {
const char* module_name() { return "jamix_arches"; }
}  // namespace jamix::arches
