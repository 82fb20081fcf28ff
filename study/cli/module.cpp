// Module identity, printed by `jamix --version` so a user can tell which
// modules a binary was built with.
namespace jamix::study {
const char* module_name() { return "jamix_study"; }
}  // namespace jamix::study
