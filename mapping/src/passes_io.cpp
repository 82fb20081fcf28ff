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
  // Runs from before the surface record have 8 columns; x_buried, t_buried then stay NaN.
  const bool buried = line.rfind(header + ",x_buried,t_buried", 0) == 0;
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
    if (buried) {
      std::size_t at = std::string::npos;  // the 8th comma: x_buried follows it
      for (std::size_t i = 0, commas = 0; i < line.size(); ++i)
        if (line[i] == ',' && ++commas == 8) {
          at = i;
          break;
        }
      if (at == std::string::npos || std::sscanf(line.c_str() + at + 1, "%lf,%lf", &p.x_buried, &p.t_buried) != 2)
        throw InputError(fmt::format("{}:{}: expected 10 comma-separated values (x_buried, t_buried last), found '{}'",
                                     path, lineno, line));
    }
    p.id = id;
    p.state = state;
    f.passes.push_back(p);
    f.first.push_back(first != 0);
  }
  return f;
}

}  // namespace jamix::mapping
