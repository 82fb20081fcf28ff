#include "jamix/arches/events.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <istream>
#include <ostream>

#include "jamix/dem/errors.hpp"

namespace jamix::arches {

const char* to_string(EventKind kind) {
  switch (kind) {
    case EventKind::Jam: return "jam";
    case EventKind::Unjam: return "unjam";
    case EventKind::ValveOpen: return "valve_open";
    case EventKind::ValveClose: return "valve_close";
  }
  return "?";
}

EventKind parse_event_kind(const std::string& name) {
  for (EventKind k : {EventKind::Jam, EventKind::Unjam, EventKind::ValveOpen, EventKind::ValveClose})
    if (name == to_string(k)) return k;
  throw InputError(
      fmt::format("event = \"{}\": allowed \"jam\", \"unjam\", \"valve_open\", \"valve_close\"", name));
}

nlohmann::json to_json(const Event& e) {
  nlohmann::json j = e.extra.is_object() ? e.extra : nlohmann::json::object();
  j["t"] = e.t;
  j["event"] = to_string(e.kind);
  j["orifice"] = e.orifice;
  return j;
}

Event event_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(fmt::format("{}: an event must be a JSON object", where));
  for (const char* key : {"t", "event", "orifice"})
    if (!j.contains(key)) throw InputError(fmt::format("{}: event has no key '{}' (needs t, event, orifice)", where, key));
  Event e;
  if (!j["t"].is_number()) throw InputError(fmt::format("{}: t = {} is not a number", where, j["t"].dump()));
  e.t = j["t"].get<double>();
  if (!std::isfinite(e.t)) throw InputError(fmt::format("{}: t = {} is not finite", where, e.t));
  if (!j["event"].is_string())
    throw InputError(fmt::format("{}: event = {} is not a string", where, j["event"].dump()));
  try {
    e.kind = parse_event_kind(j["event"].get<std::string>());
  } catch (const InputError& err) {
    throw InputError(fmt::format("{}: {}", where, err.what()));
  }
  if (!j["orifice"].is_number_integer() || j["orifice"].get<long long>() < 1)
    throw InputError(fmt::format("{}: orifice = {}: must be an integer >= 1", where, j["orifice"].dump()));
  e.orifice = j["orifice"].get<int>();
  e.extra = j;
  e.extra.erase("t");
  e.extra.erase("event");
  e.extra.erase("orifice");
  return e;
}

void write_event_line(std::ostream& out, const Event& e) { out << to_json(e).dump() << '\n'; }

std::vector<Event> read_events_jsonl(std::istream& in, const std::string& source) {
  std::vector<Event> events;
  std::string line;
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (std::all_of(line.begin(), line.end(), [](unsigned char c) { return std::isspace(c); })) continue;
    const std::string where = fmt::format("{}:{}", source, lineno);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::parse_error& err) {
      throw InputError(fmt::format("{}: not valid JSON ({})", where, err.what()));
    }
    events.push_back(event_from_json(j, where));
  }
  return events;
}

std::vector<Event> read_events_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError(fmt::format("cannot open events file '{}'", path));
  return read_events_jsonl(f, path);
}

void sort_events(std::vector<Event>& events) {
  std::stable_sort(events.begin(), events.end(), [](const Event& a, const Event& b) { return a.t < b.t; });
}

}  // namespace jamix::arches
