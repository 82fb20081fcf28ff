#include "jamix/mapping/passes_io.hpp"

#include <fmt/format.h>

#include <fstream>
#include <sstream>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

PassFile read_passes_csv_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot open pass records '{}'", path));
  std::string line;
  if (!std::getline(in, line)) throw InputError(fmt::format("{}: empty file", path));
  const std::string header = "id,color,t_entry,t_exit,x_entry,x_exit,state,first";
  if (line.rfind(header, 0) != 0)
    throw InputError(fmt::format("{}:1: expected the header '{}', found '{}'", path, header, line));
  PassFile f;
  long lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    PassRecord p;
    long long id;
    unsigned state;
    int first;
    if (std::sscanf(line.c_str(), "%lld,%d,%lf,%lf,%lf,%lf,%u,%d", &id, &p.color, &p.t_entry, &p.t_exit, &p.x_entry,
                    &p.x_exit, &state, &first) != 8)
      throw InputError(fmt::format("{}:{}: expected 8 comma-separated values, found '{}'", path, lineno, line));
    p.id = id;
    p.state = state;
    f.passes.push_back(p);
    f.first.push_back(first != 0);
  }
  return f;
}

}  // namespace jamix::mapping
